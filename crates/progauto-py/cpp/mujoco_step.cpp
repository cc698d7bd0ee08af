// progauto: the plant's part of one step of progauto.sim's native loop
// (crates/progauto-py/src/loop_kernel.rs), through MuJoCo's own functions.
//
// The function addresses come from the libmujoco that the `mujoco` Python package has
// loaded (looked up by name with ctypes), so no MuJoCo header is needed here and the
// library is the one the Python side uses. The calls and their order are exactly those
// of progauto.plant.Plant._step_trusted: mj_applyFT of the person's wrench at the tool
// point into qfrc_applied, then mj_step2 (integrate), then mj_step1 (positions and
// velocities of the new state). Compiled with cpp/pinocchio_terms.cpp by build.rs.
//
// Errors: MuJoCo's default error handler ends the process (mju_error does not return).
// The Python bindings intercept errors around each call they make with a thread-local
// log handler that throws; called directly, these functions have none, so this file does
// the same (_mjPRIVATE_setTlsLogHandler, the mechanism MuJoCo documents for mj_loadXML):
// an error becomes a return code and a message, and the caller raises a Python exception.
// Warnings and other messages go on to the handler that was active before.

#include <cstdio>
#include <cstring>
#include <exception>

namespace {

// The leading fields of MuJoCo's mjLogMessage (mjtype.h, MuJoCo >= 3.4), all this file
// reads: level (mjtLogLevel; mjLOG_ERROR = 3), topic, subject.
struct LogMessagePrefix {
  int level;
  int topic;
  char subject[1024];
};
typedef void (*LogHandler)(const void* msg);
typedef LogHandler (*SetTlsLogHandler)(LogHandler handler);
typedef LogHandler (*GetGlobalLogHandler)();

constexpr int kLogError = 3;

struct MujocoError : std::exception {
  char message[1024];
};

thread_local LogHandler tls_previous = nullptr;
thread_local GetGlobalLogHandler tls_global = nullptr;

void intercept(const void* msg) {
  const LogMessagePrefix* m = static_cast<const LogMessagePrefix*>(msg);
  if (m->level == kLogError) {
    MujocoError e;
    std::snprintf(e.message, sizeof(e.message), "%s", m->subject);
    throw e;
  }
  LogHandler next = tls_previous ? tls_previous : (tls_global ? tls_global() : nullptr);
  if (next) next(msg);
}

}  // namespace

extern "C" {

typedef void (*pa_mj_step_fn)(const void* m, void* d);
typedef void (*pa_mj_apply_ft_fn)(const void* m, void* d, const double* force,
                                  const double* torque, const double* point, int body,
                                  double* qfrc_target);

// Returns 0, or 1 with MuJoCo's error message in `err` (NUL-terminated).
int pa_mj_step(pa_mj_step_fn step1, pa_mj_step_fn step2, pa_mj_apply_ft_fn apply_ft,
               void* set_tls_log_handler, void* get_global_log_handler, const void* m,
               void* d, const double* wrench, const double* point, int body,
               double* qfrc_target, char* err, unsigned long errlen) noexcept {
  SetTlsLogHandler set_tls = reinterpret_cast<SetTlsLogHandler>(set_tls_log_handler);
  tls_global = reinterpret_cast<GetGlobalLogHandler>(get_global_log_handler);
  tls_previous = set_tls(intercept);
  int rc = 0;
  try {
    apply_ft(m, d, wrench, wrench + 3, point, body, qfrc_target);
    step2(m, d);
    step1(m, d);
  } catch (const MujocoError& e) {
    std::snprintf(err, errlen, "%s", e.message);
    rc = 1;
  } catch (...) {
    std::snprintf(err, errlen, "%s", "an unknown C++ exception");
    rc = 1;
  }
  set_tls(tls_previous);
  return rc;
}

}  // extern "C"
