// progauto: the plant's part of one step of progauto.sim's native loop
// (crates/progauto-py/src/loop_kernel.rs), through MuJoCo's own functions.
//
// The function addresses come from the libmujoco that the `mujoco` Python package has
// loaded (looked up by name with ctypes), so no MuJoCo header is needed here and the
// library is the one the Python side uses. The calls and their order are exactly those
// of progauto.plant.Plant._step_trusted: mj_applyFT of the person's wrench at the tool
// point into qfrc_applied, then mj_step2 (integrate), then mj_step1 (positions and
// velocities of the new state). Compiled with cpp/pinocchio_terms.cpp by build.rs.

extern "C" {

typedef void (*pa_mj_step_fn)(const void* m, void* d);
typedef void (*pa_mj_apply_ft_fn)(const void* m, void* d, const double* force,
                                  const double* torque, const double* point, int body,
                                  double* qfrc_target);

// Returns 0; 1 if a MuJoCo error surfaced as a C++ exception (the Python bindings'
// error handler throws one), which must not unwind into Rust.
int pa_mj_step(pa_mj_step_fn step1, pa_mj_step_fn step2, pa_mj_apply_ft_fn apply_ft,
               const void* m, void* d, const double* wrench, const double* point, int body,
               double* qfrc_target) noexcept {
  try {
    apply_ft(m, d, wrench, wrench + 3, point, body, qfrc_target);
    step2(m, d);
    step1(m, d);
  } catch (...) {
    return 1;
  }
  return 0;
}

}  // extern "C"
