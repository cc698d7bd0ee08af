"""Cost of one ``Controller`` step called from Python with numpy inputs.

Usage: ``python benches/bench_python_step.py [--calls N]``

The skill is taught first (a free demonstration on the point-mass plant of
benches/_session.py), then a guided session of 3000 cycles is recorded in closed loop
(person 15 % slower than taught, a 4 mm offset, a 25 N push through the fixture). The
benchmark replays that session's measurements (numpy arrays made beforehand), restarting
the controller at the segment start every 3000 calls outside the timed region, and times
every call individually with ``time.perf_counter_ns`` (the median cost of an empty timed
interval is measured separately and subtracted). The cyclic garbage collector is paused
while timing (reference counting still frees each temporary).

Timed calls:

* ``step``: returns a fresh ``StepRecord`` (nothing read from it);
* ``step + rec.f_tau``: the same and the wrench read from it (one fresh array);
* ``step_into``: writes F_tau into a caller-owned array;
* ``step_into + record_into``: and every signal into a caller-owned row;
* ``step_into, damping_update_period=N``: the damping's double diagonalisation (Cholesky,
  inverse, 6x6 eigendecomposition) on the other schedule than the default (10 cycles if the
  default is every cycle, every cycle otherwise);
* ``step_robot (7 DoF)``: joint-space arrays of a 7-DoF arm (random SPD M, C, J, J_dot,
  q_dot, held fixed) mapped to the task space in the core, torque into ``tau_out``;
* ``np.empty(6)``, ``np.array(list of 6)``: one fresh numpy array, for scale.

Writes benches/results/python_step.json and python_step.md. Goal (issue): median <= 3 us
per step call.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

import _common as common
import _session as session
import progauto

GOAL_MEDIAN_US = 3.0


def random_arm(seed: int = 3) -> dict[str, np.ndarray]:
    """Fixed 7-DoF joint-space arrays: SPD M (kg m^2), C, a full-rank J, J_dot, q_dot."""
    rng = np.random.default_rng(seed)
    d = np.sqrt(np.array([2.5, 2.2, 1.2, 0.9, 0.3, 0.15, 0.05]))
    s = rng.normal(size=(7, 7)) * 0.15
    m = d[:, None] * (np.eye(7) + 0.5 * (s + s.T)) * d[None, :]
    m = 0.5 * (m + m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    j = rng.normal(size=(6, 7)) * 0.4
    j[:, :6] += np.diag([0.6, 0.6, 0.5, 1.0, 1.0, 1.0])
    return {
        "m": m,
        "c": rng.normal(size=(7, 7)) * 0.02,
        "j": j,
        "j_dot": rng.normal(size=(6, 7)) * 0.01,
        "q_dot": rng.normal(size=7) * 0.05,
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--calls", type=int, default=102_000, help="timed calls per case (default 102000)"
    )
    args = ap.parse_args()
    n_calls = int(args.calls)

    info = common.machine_info()
    common.print_machine(info)

    t0 = time.perf_counter()
    sess = session.record_guided()
    setup_s = time.perf_counter() - t0
    steps = len(sess.p)
    dt, lam, c_x = session.DT, sess.lam, sess.c_x
    P, Q, V, F = sess.p, sess.q, sess.v, sess.f_h
    ctrl = progauto.Controller(sess.params)

    # The replay reproduces the closed-loop run exactly.
    f_ref = sess.signal("f_tau")
    out = np.zeros(6)
    sess.restart(ctrl)
    for k in range(steps):
        ctrl.step_into(dt, P[k], Q[k], V[k], F[k], lam, c_x, out)
        if not np.array_equal(out, f_ref[k]):
            raise SystemExit(f"replay differs from the recorded session at step {k}")
    print(
        f"setup: taught + recorded a guided session of {steps} cycles in {setup_s:.2f} s; replay exact"
    )

    overhead = common.timer_overhead_ns()
    print(
        f"timer overhead (empty perf_counter_ns interval, median): {overhead:.0f} ns, subtracted\n"
    )
    pc = time.perf_counter_ns

    def replay(body: Callable[[int], int], c: progauto.Controller | None = None) -> np.ndarray:
        """Runs ``body(k)`` (which returns the ns of its timed call) over n_calls, restarting
        the session on ``c`` (default ``ctrl``) every ``steps`` calls outside the timed
        region."""
        samples = np.empty(n_calls, dtype=np.int64)
        i = 0
        while i < n_calls:
            sess.restart(c or ctrl)
            for k in range(min(steps, n_calls - i)):
                samples[i] = body(k)
                i += 1
        return samples

    def b_step(k: int) -> int:
        a, b, c, d = P[k], Q[k], V[k], F[k]
        t0 = pc()
        ctrl.step(dt, a, b, c, d, lam, c_x)
        t1 = pc()
        return t1 - t0

    def b_step_read(k: int) -> int:
        a, b, c, d = P[k], Q[k], V[k], F[k]
        t0 = pc()
        ctrl.step(dt, a, b, c, d, lam, c_x).f_tau
        t1 = pc()
        return t1 - t0

    def b_step_into(k: int) -> int:
        a, b, c, d = P[k], Q[k], V[k], F[k]
        t0 = pc()
        ctrl.step_into(dt, a, b, c, d, lam, c_x, out)
        t1 = pc()
        return t1 - t0

    # The same with the damping decomposition on the other schedule than the default.
    alt_period = 10 if sess.params.damping_update_period == 1 else 1
    ctrl10 = progauto.Controller(sess.params.replace(damping_update_period=alt_period))

    def b_step_into_period10(k: int) -> int:
        a, b, c, d = P[k], Q[k], V[k], F[k]
        t0 = pc()
        ctrl10.step_into(dt, a, b, c, d, lam, c_x, out)
        t1 = pc()
        return t1 - t0

    row = np.zeros(progauto.signal_length())

    def b_step_into_record(k: int) -> int:
        a, b, c, d = P[k], Q[k], V[k], F[k]
        t0 = pc()
        ctrl.step_into(dt, a, b, c, d, lam, c_x, out)
        ctrl.record_into(row)
        t1 = pc()
        return t1 - t0

    arm = random_arm()
    am, ac, aj, ajd, aqd = arm["m"], arm["c"], arm["j"], arm["j_dot"], arm["q_dot"]
    tau_out = np.zeros(7)
    ts = progauto.task_space(am, ac, aj, ajd, aqd)
    if ts.singular:
        raise SystemExit("the random 7-DoF arm is singular; pick another seed")

    def b_step_robot(k: int) -> int:
        a, b, d = P[k], Q[k], F[k]
        t0 = pc()
        ctrl.step_robot(dt, a, b, d, am, ac, aj, ajd, aqd, tau_out)
        t1 = pc()
        return t1 - t0

    six = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    cases: list[tuple[str, Callable[[], np.ndarray]]] = [
        ("step", lambda: replay(b_step)),
        ("step + rec.f_tau", lambda: replay(b_step_read)),
        ("step_into", lambda: replay(b_step_into)),
        ("step_into + record_into", lambda: replay(b_step_into_record)),
        (
            f"step_into, damping_update_period={alt_period}",
            lambda: replay(b_step_into_period10, ctrl10),
        ),
        ("step_robot (7 DoF)", lambda: replay(b_step_robot)),
        ("np.empty(6)", lambda: common.time_each(lambda: np.empty(6), n_calls)),
        ("np.array(list of 6)", lambda: common.time_each(lambda: np.array(six), n_calls)),
    ]
    # kappa at the start of each cycle; cycles at kappa = 0 and > 0 are reported apart too
    # (with D recomputed every cycle, kappa = 0 skips the decomposition: D = D_0).
    kappa = sess.signal("kappa").ravel()
    kappa_before = np.concatenate(([sess.params.kappa_0], kappa[:-1]))
    stiff = (kappa_before > 0.0)[np.arange(n_calls) % steps]
    results: dict[str, dict[str, float]] = {}
    with common.GcPaused():
        replay(b_step_into)  # warm-up
        for name, run in cases:
            samples = run()
            results[name] = common.stats_us(samples, overhead)
            # (Not for step_robot: its v = J q_dot is fixed, so its kappa history differs.)
            if name in ("step", "step_into"):
                results[f"  {name}, cycles with kappa > 0"] = common.stats_us(
                    samples[stiff], overhead
                )
                results[f"  {name}, cycles with kappa = 0"] = common.stats_us(
                    samples[~stiff], overhead
                )
    # The two array cases include one lambda call each; report that as measured (an
    # upper bound of the array's cost).

    headers = ["call", "calls", "median us", "p99 us", "p99.9 us", "max us", "mean us"]
    rows = [
        [name, r["n"], r["median_us"], r["p99_us"], r["p999_us"], r["max_us"], r["mean_us"]]
        for name, r in results.items()
    ]
    print(common.text_table(headers, rows))
    goals = {
        name: {
            "median_us": results[name]["median_us"],
            "median_us_kappa_positive": results.get(f"  {name}, cycles with kappa > 0", {}).get(
                "median_us"
            ),
            "goal_us": GOAL_MEDIAN_US,
            "met": results[name]["median_us"] <= GOAL_MEDIAN_US,
        }
        for name in ("step", "step_into", "step_robot (7 DoF)")
    }
    print(f"\n{np.mean(~stiff) * 100:.0f} % of the session's cycles start at kappa = 0")
    for name, g in goals.items():
        at_k = (
            ""
            if g["median_us_kappa_positive"] is None
            else f" ({g['median_us_kappa_positive']:.3f} us at kappa > 0)"
        )
        print(
            f"goal median <= {GOAL_MEDIAN_US:g} us: {name}: {g['median_us']:.3f} us over the session"
            f"{at_k} -> {'met' if g['met'] else 'NOT met'}"
        )
    print("(np.empty / np.array rows include one Python lambda call around the array)")

    data = {
        "benchmark": "python_step",
        "machine": info,
        "setup": {
            "session": "guided, 3000 cycles at 1 kHz, point-mass plant, person 15 % slower, 25 N push",
            "params": "Params() defaults",
            "damping_update_period": sess.params.damping_update_period,
            "timer_overhead_ns": overhead,
            "gc": "cyclic GC paused while timing",
            "replays": "controller restarted at the segment start every 3000 calls, outside the timing",
            "fraction_of_cycles_at_kappa_0": float(np.mean(~stiff)),
        },
        "results": results,
        "goals": goals,
        "load_average_at_end": common.load_average(),
    }
    md = (
        "### Python step cost (`benches/bench_python_step.py`)\n\n" + common.machine_md(info) + "\n"
    )
    md += common.md_table(headers, rows) + "\n\n"
    md += (
        f"Each call timed alone with `perf_counter_ns` ({overhead:.0f} ns timer overhead subtracted), "
        f"guided session replayed, GC paused; {np.mean(~stiff) * 100:.0f} % of its cycles start at "
        f"kappa = 0; damping_update_period = {sess.params.damping_update_period}. "
        "Goal: median <= 3 us per step: "
        + "; ".join(
            f"{n} {g['median_us']:.2f} us"
            + (
                ""
                if g["median_us_kappa_positive"] is None
                else f", {g['median_us_kappa_positive']:.2f} us at kappa > 0"
            )
            + f" ({'met' if g['met'] else 'not met'})"
            for n, g in goals.items()
        )
        + ".\n"
    )
    jp, mp = common.write_results("python_step", data, md)
    print(f"\nwrote {jp} and {mp}")


if __name__ == "__main__":
    main()
