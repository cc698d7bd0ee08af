"""progauto's CartesianDmp against peer DMP libraries on the same work.

Usage (the peers are installed only for this benchmark, e.g. in a virtualenv that also
sees progauto):

    python -m venv --system-site-packages /tmp/peers && \
        /tmp/peers/bin/pip install movement_primitives pydmps scipy pytransform3d
    /tmp/peers/bin/python benches/bench_peers.py

(movement_primitives 0.9.1 declares no dependencies on PyPI: it needs scipy and
pytransform3d beside it; pydmps needs scipy for imitate_path.)

The demonstration is the core's test demonstration (crates/progauto-core/src/dmp.rs,
``demo(6.0, 1000.0)``): 6 s at 1 kHz, a 0.5 m minimum-jerk reach with a 10 cm sideways
detour and a 60 deg rotation about a tilted axis, start and goal at the same height.
Every library gets the same number of kernels, progauto's default ``Params().n_kernels``,
and otherwise its own defaults:

* progauto ``CartesianDmp``: ``fit``; ``reset`` + ``step(dt)`` per step (returns p, q, v,
  a as fresh arrays); ``rollout`` (one call, the whole trajectory).
* movement_primitives ``CartesianDMP`` (execution_time 6 s, dt = int_dt = 1 ms):
  ``imitate``; ``step`` per step with its shipped fast path (Cython ``dmp_fast``: RK4 for
  position, Euler for the quaternion, the default), with Euler (Cython) for position, and
  with the pure-Python step functions; ``open_loop`` (its batch rollout). It evaluates its
  forcing term one step ahead (at the end of each integration step); it is compared as
  shipped.
* pydmps ``DMPs_discrete`` (position only, n_dmps = 3, dt = 1/6000 of its unit run time):
  ``imitate_path``; ``step`` per step; ``rollout``. As shipped it offsets a goal by 1e-4
  on every axis where start and goal coincide (here x and z), and scales its forcing term
  by (goal - start).

Accuracy: the step-by-step rollout from the demonstration's start against the
demonstration, t in [0, 6] s: RMS and max position error, RMS orientation error (geodesic
angle); the error at t = 6 s (end of the demonstration) and at t = 8 s (2 s later: does it
settle on the goal or drift?). Times: per step call timed individually
(``perf_counter_ns``, timer overhead subtracted, GC paused), fit and batch rollout the
median of repeated calls.

Writes benches/results/peers.json and peers.md. Goals (issue): progauto's step >= 20x and
fit >= 100x faster than movement_primitives' CartesianDMP, at better rollout accuracy.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import _common as common
import progauto

DURATION = 6.0
RATE = 1000.0
DT = 1.0 / RATE
SETTLE = 2.0  # s simulated beyond the demonstration
GOAL_STEP_SPEEDUP = 20.0
GOAL_FIT_SPEEDUP = 100.0

# ---------------------------------------------------------------- the demonstration


def q_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, av = a[0], a[1:]
    bw, bv = b[0], b[1:]
    return np.concatenate(([aw * bw - av @ bv], aw * bv + bw * av + np.cross(av, bv)))


def q_exp(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate(([math.cos(n)], v * (math.sin(n) / n)))


def demo(
    duration: float = DURATION, rate: float = RATE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """dmp.rs ``tests::demo``: t (n,), p (n, 3), q (n, 4) [w, x, y, z]."""
    n = int(round(duration * rate)) + 1
    p0 = np.array([0.4, -0.25, 0.3])
    p1 = np.array([0.4, 0.25, 0.3])
    axis = np.ones(3) / math.sqrt(3.0)
    q0 = q_exp(np.array([1.0, 0.0, 0.0]) * (math.pi / 2.0))
    t = np.arange(n) / rate
    u = np.clip(t / duration, 0.0, 1.0)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    bump = np.sin(math.pi * s) ** 2
    p = p0 + np.outer(s, p1 - p0) + np.outer(bump, [0.10, 0.0, 0.0])
    q = np.array([q_mul(q_exp(axis * (math.radians(60.0) / 2.0 * sk)), q0) for sk in s])
    return t, p, q


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle between orientations, rows of (n, 4) [w, x, y, z]."""
    d = np.abs(np.sum(a * b, axis=1)) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return 2.0 * np.arccos(np.clip(d, -1.0, 1.0))


def accuracy(
    p: np.ndarray, q: np.ndarray | None, t_demo: np.ndarray, p_demo: np.ndarray, q_demo: np.ndarray
) -> dict[str, float | None]:
    """Errors of a rollout sampled at 1 kHz from t = 0 for at least DURATION + SETTLE s."""
    n = len(t_demo)
    k_end = n - 1
    k_settle = k_end + int(round(SETTLE * RATE))
    ep = np.linalg.norm(p[:n] - p_demo, axis=1)
    out: dict[str, float | None] = {
        "rms_pos_um": float(np.sqrt(np.mean(ep**2)) * 1e6),
        "max_pos_um": float(ep.max() * 1e6),
        "end_pos_um": float(np.linalg.norm(p[k_end] - p_demo[-1]) * 1e6),
        "settled_pos_um": float(np.linalg.norm(p[k_settle] - p_demo[-1]) * 1e6),
        "rms_rot_mrad": None,
        "end_rot_mrad": None,
        "settled_rot_mrad": None,
    }
    if q is not None:
        eo = angle_between(q[:n], q_demo)
        out["rms_rot_mrad"] = float(np.sqrt(np.mean(eo**2)) * 1e3)
        out["end_rot_mrad"] = float(angle_between(q[k_end : k_end + 1], q_demo[-1:])[0] * 1e3)
        out["settled_rot_mrad"] = float(
            angle_between(q[k_settle : k_settle + 1], q_demo[-1:])[0] * 1e3
        )
    return out


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


# ---------------------------------------------------------------- the libraries


def bench_progauto(
    t: np.ndarray, p: np.ndarray, q: np.ndarray, n_kernels: int, overhead: float
) -> dict[str, Any]:
    params = progauto.Params()
    dmp = progauto.CartesianDmp.fit(t, p, q, params)
    fit_s = median_seconds(lambda: progauto.CartesianDmp.fit(t, p, q, params), 21)
    total = int(round((DURATION + SETTLE) * RATE)) + 1
    rollout_s = median_seconds(lambda: dmp.rollout(p[0], q[0], DT, DURATION + SETTLE), 11)
    rp, rq = dmp.rollout(p[0], q[0], DT, DURATION + SETTLE)

    # Step by step: reset, then step(dt) returns the reference at the state before it.
    p0, q0 = p[0].copy(), q[0].copy()
    pc = time.perf_counter_ns
    step, reset = dmp.step, dmp.reset
    ps = np.empty((total, 3))
    qs = np.empty((total, 4))
    reset(p0, q0)
    for k in range(total):
        pk, qk, _, _ = step(DT)
        ps[k], qs[k] = pk, qk
    if not (np.array_equal(ps, rp) and np.array_equal(qs, rq)):
        raise SystemExit("progauto: reset + step does not reproduce rollout()")
    n_calls = 17 * (int(round(DURATION * RATE)) + 1)
    samples = np.empty(n_calls, dtype=np.int64)
    per = int(round(DURATION * RATE)) + 1
    i = 0
    with common.GcPaused():
        while i < n_calls:
            reset(p0, q0)
            for _ in range(min(per, n_calls - i)):
                t0 = pc()
                step(DT)
                t1 = pc()
                samples[i] = t1 - t0
                i += 1
    return {
        "library": f"progauto {progauto.__version__}",
        "what": "CartesianDmp (position + orientation)",
        "n_kernels": dmp.n_kernels,
        "fit_s": fit_s,
        "step": common.stats_us(samples, overhead),
        "step_variant": "reset + step(dt), 4 fresh arrays per call",
        "rollout_s": rollout_s,
        "rollout_steps": total - 1,
        "accuracy": accuracy(ps, qs, t, p, q),
    }


def bench_movement_primitives(
    t: np.ndarray, p: np.ndarray, q: np.ndarray, n_kernels: int, overhead: float
) -> list[dict[str, Any]]:
    try:
        import movement_primitives
        from movement_primitives.dmp import CartesianDMP
        from movement_primitives.dmp import _cartesian_dmp as mp_cart
        from movement_primitives.dmp import _dmp as mp_dmp
    except ImportError as e:
        print(f"movement_primitives not available: {e}")
        return []
    version = getattr(movement_primitives, "__version__", common.version_of("movement_primitives"))
    y = np.hstack((p, q))

    def make() -> CartesianDMP:
        d = CartesianDMP(execution_time=DURATION, dt=DT, n_weights_per_dim=n_kernels, int_dt=DT)
        d.imitate(t, y)
        return d

    dmp = make()
    fit_s = median_seconds(make, 5)
    open_loop_s = median_seconds(lambda: dmp.open_loop(run_t=DURATION + SETTLE), 3)
    total = int(round((DURATION + SETTLE) * RATE)) + 1
    per = int(round(DURATION * RATE))

    variants: list[tuple[str, dict[str, Callable[..., Any]], int]] = []
    if (
        "rk4-cython" in mp_dmp.DMP_STEP_FUNCTIONS
        and "cython" in mp_cart.CARTESIAN_DMP_STEP_FUNCTIONS
    ):
        variants.append(
            (
                "step, shipped default (Cython dmp_fast: RK4 position, Euler quaternion)",
                {},
                5,
            )
        )
        variants.append(
            (
                "step, Euler (Cython dmp_fast)",
                {"step_function": mp_dmp.DMP_STEP_FUNCTIONS["euler-cython"]},
                5,
            )
        )
    else:
        print("movement_primitives: the Cython dmp_fast module is not available")
    variants.append(
        (
            "step, pure Python (RK4 position, Euler quaternion)",
            {
                "step_function": mp_dmp.DMP_STEP_FUNCTIONS["rk4"],
                "quaternion_step_function": mp_cart.CARTESIAN_DMP_STEP_FUNCTIONS["python"],
            },
            1,
        )
    )
    out = []
    pc = time.perf_counter_ns
    for name, kw, rollouts in variants:
        # Accuracy from a step-by-step rollout of DURATION + SETTLE s.
        dmp.reset()
        yk, ydk = dmp.start_y.copy(), np.zeros(6)
        traj = np.empty((total, 7))
        traj[0] = yk
        for k in range(1, total):
            yk, ydk = dmp.step(yk, ydk, **kw)
            traj[k] = yk
        acc = accuracy(traj[:, :3], traj[:, 3:], t, p, q)
        samples = np.empty(rollouts * per, dtype=np.int64)
        i = 0
        step = dmp.step
        with common.GcPaused():
            for _ in range(rollouts):
                dmp.reset()
                yk, ydk = dmp.start_y.copy(), np.zeros(6)
                for _ in range(per):
                    t0 = pc()
                    yk, ydk = step(yk, ydk, **kw)
                    t1 = pc()
                    samples[i] = t1 - t0
                    i += 1
        out.append(
            {
                "library": f"movement_primitives {version}",
                "what": "CartesianDMP (position + orientation)",
                "n_kernels": n_kernels,
                "fit_s": fit_s,
                "step": common.stats_us(samples, overhead),
                "step_variant": name,
                "rollout_s": open_loop_s,
                "rollout_steps": total - 1,
                "rollout_variant": "open_loop (shipped default step functions)",
                "accuracy": acc,
            }
        )
    return out


def bench_pydmps(
    t: np.ndarray, p: np.ndarray, q: np.ndarray, n_kernels: int, overhead: float
) -> list[dict[str, Any]]:
    try:
        import pydmps.dmp_discrete
    except ImportError as e:
        print(f"pydmps not available: {e}")
        return []
    version = common.version_of("pydmps")
    steps = int(round(DURATION * RATE))
    dt = 1.0 / steps  # pydmps runs a unit run time; 1/6000 of it is 1 ms here

    def make() -> Any:
        d = pydmps.dmp_discrete.DMPs_discrete(n_dmps=3, n_bfs=n_kernels, dt=dt)
        d.imitate_path(y_des=p.T.copy())
        return d

    dmp = make()
    if dmp.timesteps != steps:
        raise SystemExit(f"pydmps: {dmp.timesteps} timesteps, expected {steps}")
    fit_s = median_seconds(make, 3)
    total = int(round((DURATION + SETTLE) * RATE)) + 1
    rollout_s = median_seconds(lambda: dmp.rollout(timesteps=total - 1), 3)
    # Step by step; state after step k is at t = (k + 1) ms.
    dmp.reset_state()
    traj = np.empty((total, 3))
    traj[0] = dmp.y0
    for k in range(1, total):
        yk, _, _ = dmp.step()
        traj[k] = yk
    acc = accuracy(traj, None, t, p, q)
    samples = np.empty(5 * steps, dtype=np.int64)
    pc = time.perf_counter_ns
    i = 0
    step = dmp.step
    with common.GcPaused():
        for _ in range(5):
            dmp.reset_state()
            for _ in range(steps):
                t0 = pc()
                step()
                t1 = pc()
                samples[i] = t1 - t0
                i += 1
    return [
        {
            "library": f"pydmps {version}",
            "what": "DMPs_discrete (position only, 3 DMPs)",
            "n_kernels": n_kernels,
            "fit_s": fit_s,
            "step": common.stats_us(samples, overhead),
            "step_variant": "step()",
            "rollout_s": rollout_s,
            "rollout_steps": total - 1,
            "rollout_variant": "rollout()",
            "accuracy": acc,
            "note": "as shipped: goal offset by 1e-4 on x and z (start == goal there), forcing scaled by (goal - start)",
        }
    ]


# ---------------------------------------------------------------- main


def fmt(v: float | None, scale: float = 1.0) -> object:
    return "n/a" if v is None else v * scale


def main() -> None:
    info = common.machine_info(["movement_primitives", "pydmps", "scipy", "pytransform3d"])
    common.print_machine(info)
    t, p, q = demo()
    n_kernels = progauto.Params().n_kernels
    print(
        f"demonstration: {len(t)} samples over {DURATION:g} s; {n_kernels} kernels each (progauto's default)"
    )
    print("note: movement_primitives evaluates its forcing term one step ahead (at the end of each")
    print("      integration step); it is compared as shipped.\n")
    overhead = common.timer_overhead_ns()

    rows_data: list[dict[str, Any]] = [bench_progauto(t, p, q, n_kernels, overhead)]
    rows_data += bench_movement_primitives(t, p, q, n_kernels, overhead)
    rows_data += bench_pydmps(t, p, q, n_kernels, overhead)

    headers_t = ["library / step", "fit ms", "step median us", "step p99 us", "rollout 8 s ms"]
    rows_t = [
        [
            f"{r['library']}: {r['step_variant']}",
            r["fit_s"] * 1e3,
            r["step"]["median_us"],
            r["step"]["p99_us"],
            r["rollout_s"] * 1e3,
        ]
        for r in rows_data
    ]
    headers_a = [
        "library / step",
        "RMS pos um",
        "max pos um",
        "RMS rot mrad",
        "pos at 6 s um",
        "rot at 6 s mrad",
        "pos at 8 s um",
        "rot at 8 s mrad",
    ]
    rows_a = [
        [
            f"{r['library']}: {r['step_variant']}",
            r["accuracy"]["rms_pos_um"],
            r["accuracy"]["max_pos_um"],
            fmt(r["accuracy"]["rms_rot_mrad"]),
            r["accuracy"]["end_pos_um"],
            fmt(r["accuracy"]["end_rot_mrad"]),
            r["accuracy"]["settled_pos_um"],
            fmt(r["accuracy"]["settled_rot_mrad"]),
        ]
        for r in rows_data
    ]
    print(
        "times (fit: median of repeats; step: per call, timed individually; rollout: one batch call)"
    )
    print(common.text_table(headers_t, rows_t))
    print(
        "\naccuracy of the step-by-step rollout against the demonstration (t in [0, 6] s; goal at 6 and 8 s)"
    )
    print(common.text_table(headers_a, rows_a))

    pa = rows_data[0]
    goals: dict[str, Any] = {}
    mp_default = next(
        (
            r
            for r in rows_data
            if r["library"].startswith("movement_primitives") and "default" in r["step_variant"]
        ),
        None,
    )
    if mp_default is not None:
        step_x = mp_default["step"]["median_us"] / pa["step"]["median_us"]
        fit_x = mp_default["fit_s"] / pa["fit_s"]
        better = (
            pa["accuracy"]["rms_pos_um"] < mp_default["accuracy"]["rms_pos_um"]
            and pa["accuracy"]["rms_rot_mrad"] < mp_default["accuracy"]["rms_rot_mrad"]
        )
        goals = {
            "step_speedup_vs_movement_primitives": {
                "value": step_x,
                "goal": GOAL_STEP_SPEEDUP,
                "met": step_x >= GOAL_STEP_SPEEDUP,
            },
            "fit_speedup_vs_movement_primitives": {
                "value": fit_x,
                "goal": GOAL_FIT_SPEEDUP,
                "met": fit_x >= GOAL_FIT_SPEEDUP,
            },
            "better_rms_accuracy_than_movement_primitives": {"met": better},
        }
        print()
        print(
            f"goal step >= {GOAL_STEP_SPEEDUP:g}x faster than movement_primitives (shipped default step): {step_x:.1f}x -> {'met' if step_x >= GOAL_STEP_SPEEDUP else 'NOT met'}"
        )
        print(
            f"goal fit  >= {GOAL_FIT_SPEEDUP:g}x faster than movement_primitives: {fit_x:.0f}x -> {'met' if fit_x >= GOAL_FIT_SPEEDUP else 'NOT met'}"
        )
        print(
            f"goal better RMS position and orientation accuracy: {'met' if better else 'NOT met'}"
        )

    data = {
        "benchmark": "peers",
        "machine": info,
        "setup": {
            "demonstration": "dmp.rs tests::demo(6.0, 1000.0): 0.5 m min-jerk reach, 10 cm detour, 60 deg rotation",
            "n_kernels": n_kernels,
            "dt_s": DT,
            "timer_overhead_ns": overhead,
            "note": "movement_primitives evaluates its forcing term one step ahead; compared as shipped",
        },
        "results": rows_data,
        "goals": goals,
        "load_average_at_end": common.load_average(),
    }
    md = (
        "### progauto's DMP against peer libraries (`benches/bench_peers.py`)\n\n"
        + common.machine_md(info)
        + "\n"
    )
    md += (
        f"Same 6 s, 1 kHz demonstration (dmp.rs `demo`), {n_kernels} kernels each. movement_primitives evaluates "
        "its forcing term one step ahead; compared as shipped. pydmps is position only.\n\n"
    )
    md += common.md_table(headers_t, rows_t) + "\n\n" + common.md_table(headers_a, rows_a) + "\n"
    if goals:
        md += (
            f"\nGoals: step {goals['step_speedup_vs_movement_primitives']['value']:.1f}x faster than "
            f"movement_primitives (goal 20x, {'met' if goals['step_speedup_vs_movement_primitives']['met'] else 'not met'}); "
            f"fit {goals['fit_speedup_vs_movement_primitives']['value']:.0f}x (goal 100x, "
            f"{'met' if goals['fit_speedup_vs_movement_primitives']['met'] else 'not met'}); better RMS accuracy: "
            f"{'met' if goals['better_rms_accuracy_than_movement_primitives']['met'] else 'not met'}.\n"
        )
    jp, mp = common.write_results("peers", data, md)
    print(f"\nwrote {jp} and {mp}")


if __name__ == "__main__":
    main()
