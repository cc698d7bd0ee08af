"""The closed loop: real-time factor, where the time goes per step, memory, and the worst
case of 10^6 consecutive ``Controller`` step calls from Python in a real taught task.

Usage: ``python benches/bench_closed_loop.py [--runs 5] [--duration 30] [--quick] ...``

Scenario: ``progauto.scenarios.run_pick_and_place(fixtures=True, seed=0, duration_s=D)``,
the paper's pick-and-place (MuJoCo plant, Pinocchio dynamics, the core controller through
``Controller.step_robot``, the simulated person), 1 kHz.

1. Real-time factor: ``--runs`` runs of ``--duration`` simulated seconds (after a 2 s
   warm-up run), ``metrics["real_time_factor"]`` (simulated s per wall s of the loop in
   ``progauto.sim.simulate``, setup and metrics excluded): median, min, max. Then one
   ``--practised-duration`` (100 s) run with the practised operator of
   ``run_modification`` (``timing_std = 0``), who reaches autonomy early in it (the
   nominal operator a little later, in 4-5 demonstrations).
2. Profile of one loop iteration: a ``--profile-duration`` run of the same scenario
   through the unchanged ``progauto.sim.simulate`` in its Python loop
   (``SimConfig.native_loop=False``: the real-time factor above is the default native
   loop, which fuses every part but the person into one call; its split is in
   ``benches/native_loop_ab.py``), with ``Dynamics``, ``Operator``,
   ``Plant`` and ``Controller`` in ``progauto.sim`` replaced by thin
   subclasses / a proxy that time ``Dynamics.compute``, ``Operator.step``,
   ``Plant.wrist_wrench``, ``Controller.step_robot``, ``Plant.step`` (the loop calls its
   unchecked part, ``Plant._step_trusted``) and
   ``Controller.record_into`` (the log row of each step) with ``perf_counter_ns``; "the rest" is the loop's wall time minus
   those (the loop body's own Python: ``plant.q``, ``J @ qd``, copies into the result
   arrays, the constraint-force mapping, gripper logic, and the instrumentation's own
   overhead, which is stated). A short cProfile run adds the top functions by own time.
3. Memory: peak resident set (VmHWM of /proc/self/status; ``ru_maxrss`` is also
   recorded, but a child's starts from its parent's resident size at fork) of a fresh
   interpreter running a ``--memory-duration`` (100 s) run, against the same interpreter
   after the imports and the robot load; the per-controller footprint: VmRSS / VmSize deltas of creating 100
   ``Controller(Params())`` (the two recording buffers are reserved with
   ``Vec::with_capacity`` and only become resident when written).
4. Python worst case: the step_robot inputs of a ``--wc-session`` s closed-loop run with
   the practised operator (teaching, guided cycles, autonomy, segment ends and the
   gripper dwell) are recorded, with the cycles at which the loop called the controller's
   state-changing methods (``start_teaching``, ``cue``, ``fit_pending``,
   ``set_null_space_posture``, ...), mapped to the task space once
   (``progauto.task_space``, outside the timing), and replayed ``--wc-calls / session`` times on one controller with ``reset()``
   between sessions, as the Rust ``worst_case`` bench does: every ``Controller.step`` call
   (numpy inputs, returns a ``StepRecord``) timed alone. The first session must give the
   closed loop's F_tau exactly. The same replay through ``step_robot`` (joint-space
   inputs, as the loop calls it) follows.

Writes benches/results/closed_loop.json and closed_loop.md. Goal (issue): closed loop
>= 20x real time (aim 50). Nothing here asserts on a time.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

import _common as common
import progauto
import progauto.sim as sim_mod
from progauto import scenarios
from progauto.operator import OperatorParams

GOAL_RTF = 20.0
AIM_RTF = 50.0
PARTS = (
    "Dynamics.compute",
    "Operator.step",
    "Plant.wrist_wrench",
    "Controller.step_robot",
    "Plant.step",
    "Controller.record_into",
)

# ---------------------------------------------------------------- 1. real-time factor


def practised() -> OperatorParams:
    """The practised operator of ``run_modification``: repeats their timing
    (``timing_std = 0``), so that autonomy is reached within the run."""
    return replace(OperatorParams(), timing_std=0.0)


def rtf_runs(runs: int, duration: float, operator: OperatorParams | None = None) -> dict[str, Any]:
    scenarios.run_pick_and_place(fixtures=True, seed=0, duration_s=2.0)  # warm-up
    out = []
    for i in range(runs):
        t0 = time.perf_counter()
        m, res = scenarios.run_pick_and_place(
            fixtures=True, seed=0, duration_s=duration, operator=operator
        )
        call_s = time.perf_counter() - t0
        steps = len(res.log)
        out.append(
            {
                "real_time_factor": float(m["real_time_factor"]),
                "loop_wall_s": float(res.wall_time_s),
                "call_wall_s": call_s,
                "steps": steps,
                "us_per_step": res.wall_time_s / steps * 1e6,
                "time_to_autonomy_s": m.get("time_to_autonomy_s"),
                "cycles_completed": m.get("cycles_completed"),
            }
        )
        print(
            f"run {i + 1}/{runs}: {duration:g} s simulated in {res.wall_time_s:.2f} s loop wall "
            f"({call_s:.2f} s with setup and metrics): {m['real_time_factor']:.1f}x real time, "
            f"{out[-1]['us_per_step']:.1f} us per step"
        )
    r = np.array([o["real_time_factor"] for o in out])
    us = np.array([o["us_per_step"] for o in out])
    return {
        "duration_s": duration,
        "operator": "nominal" if operator is None else "practised (timing_std = 0)",
        "runs": out,
        "rtf_median": float(np.median(r)),
        "rtf_min": float(r.min()),
        "rtf_max": float(r.max()),
        "us_per_step_median": float(np.median(us)),
        "goal": GOAL_RTF,
        "aim": AIM_RTF,
        "met": bool(np.median(r) >= GOAL_RTF),
        "aim_met": bool(np.median(r) >= AIM_RTF),
    }


# ---------------------------------------------------------------- 2. profile

_pc = time.perf_counter_ns


class _Timers:
    """Per-call durations (ns) of each timed part; nested timed calls count for the
    outermost one only."""

    def __init__(self) -> None:
        self.ns: dict[str, list[int]] = {p: [] for p in PARTS}
        self.depth = 0

    def wrap(self, key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        rec = self.ns[key].append
        timers = self

        def timed(*a: Any, **k: Any) -> Any:
            if timers.depth:
                return fn(*a, **k)
            timers.depth = 1
            t0 = _pc()
            try:
                return fn(*a, **k)
            finally:
                rec(_pc() - t0)
                timers.depth = 0

        return timed


class _ControllerProxy:
    """Stands in for ``progauto.Controller`` inside ``simulate``: ``step_robot`` goes
    through ``on_step_robot``; the methods the loop calls are the real bound methods
    (instance attributes, no extra frame); the properties add one Python frame each."""

    def __init__(self, ctrl: progauto.Controller, on_step_robot: Callable[..., Any]) -> None:
        self._c = ctrl
        self.step_robot = on_step_robot
        for name in ("record_into", "task_force", "set_torque_limits", "segment_dmp"):
            setattr(self, name, getattr(ctrl, name))

    autonomous = property(lambda s: s._c.autonomous)
    gripper_closed = property(lambda s: s._c.gripper_closed)
    has_pending_fit = property(lambda s: s._c.has_pending_fit)
    cycle = property(lambda s: s._c.cycle)
    clip_wrench = property(lambda s: s._c.clip_wrench)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._c, name)


class _Patched:
    """Replaces names in ``progauto.sim`` for the duration of a ``with`` block."""

    def __init__(self, **names: Any) -> None:
        self.names = names
        self.saved: dict[str, Any] = {}

    def __enter__(self) -> _Patched:
        for k, v in self.names.items():
            self.saved[k] = getattr(sim_mod, k)
            setattr(sim_mod, k, v)
        return self

    def __exit__(self, *exc: object) -> None:
        for k, v in self.saved.items():
            setattr(sim_mod, k, v)


def _python_loop(*a: Any, **k: Any) -> tuple[None, str]:
    """Stands in for ``progauto.sim._native_loop``: the run takes the Python loop."""
    return None, "instrumented: the Python loop"


def _timed_subclass(base: type, methods: dict[str, str], timers: _Timers) -> type:
    ns = {m: timers.wrap(key, getattr(base, m)) for m, key in methods.items()}
    return type(f"Timed{base.__name__}", (base,), ns)


def profile_run(duration: float) -> dict[str, Any]:
    timers = _Timers()
    dyn = _timed_subclass(sim_mod.Dynamics, {"compute": "Dynamics.compute"}, timers)
    op = _timed_subclass(sim_mod.Operator, {"step": "Operator.step"}, timers)
    timed_plant = _timed_subclass(
        # The loop calls Plant._step_trusted (Plant.step without its input checks).
        sim_mod.Plant, {"wrist_wrench": "Plant.wrist_wrench", "_step_trusted": "Plant.step"}, timers
    )
    plants: list[Any] = []

    def plant(*a: Any, **k: Any) -> Any:
        pl = timed_plant(*a, **k)
        plants.append(pl)
        return pl
    real_ctrl = sim_mod.Controller

    def make_ctrl(params: Any = None) -> _ControllerProxy:
        c = real_ctrl(params)
        px = _ControllerProxy(c, timers.wrap("Controller.step_robot", c.step_robot))
        # The loop logs each step's record with record_into (SignalLog.append, inlined).
        px.record_into = timers.wrap("Controller.record_into", c.record_into)
        return px

    # The parts are timed in the Python loop (SimConfig.native_loop=False): the native loop
    # runs all of them but the person in one call (benches/native_loop_ab.py times that).
    with _Patched(Dynamics=dyn, Operator=op, Plant=plant, Controller=make_ctrl, _native_loop=_python_loop):
        m, res = scenarios.run_pick_and_place(fixtures=True, seed=0, duration_s=duration)
    assert not res.native_loop
    steps = len(res.log)
    loop_ns = res.wall_time_s * 1e9
    # Instrumentation cost: one timed wrapper call and one proxy property read, measured.
    probe = _Timers()
    probe.ns["x"] = []
    f = probe.wrap("x", lambda: None)
    n = 200_000
    t0 = _pc()
    for _ in range(n):
        f()
    wrap_ns = (_pc() - t0) / n
    t0 = _pc()
    for _ in range(n):
        pass
    wrap_ns -= (_pc() - t0) / n
    bare = lambda: None  # noqa: E731
    t0 = _pc()
    for _ in range(n):
        bare()
    wrap_ns -= (_pc() - t0) / n
    px = _ControllerProxy(real_ctrl(), lambda *a: None)
    rc = px._c
    t0 = _pc()
    for _ in range(n):
        px.autonomous
    prop_ns = (_pc() - t0) / n
    t0 = _pc()
    for _ in range(n):
        rc.autonomous
    prop_ns -= (_pc() - t0) / n

    parts: dict[str, dict[str, Any]] = {}
    total_parts = 0.0
    for key in PARTS:
        a = np.asarray(timers.ns[key], dtype=np.float64)
        tot = float(a.sum())
        total_parts += tot
        parts[key] = {
            "calls": int(a.size),
            "us_per_step": tot / steps / 1e3,
            "share": tot / loop_ns,
            "median_us": float(np.median(a)) / 1e3 if a.size else None,
            "p99_us": float(np.percentile(a, 99)) / 1e3 if a.size else None,
            "max_us": float(a.max()) / 1e3 if a.size else None,
        }
    rest = loop_ns - total_parts
    n_wrapped = sum(parts[k]["calls"] for k in PARTS) / steps
    instr_us = (n_wrapped * wrap_ns + 4 * prop_ns) / 1e3
    parts["the rest (loop body, incl. instrumentation)"] = {
        "calls": steps,
        "us_per_step": rest / steps / 1e3,
        "share": rest / loop_ns,
        "median_us": None,
        "p99_us": None,
        "max_us": None,
    }
    # MuJoCo's own timer of mj_step (mj_step1 + mj_step2, which the plant calls): the part
    # of "Plant.step" no Python change removes.
    import mujoco

    tm = plants[-1].data.timer[int(mujoco.mjtTimer.mjTIMER_STEP)]
    mj_step_us = float(tm.duration) / max(int(tm.number), 1) * 1e6
    return {
        "duration_s": duration,
        "steps": steps,
        "loop_wall_s": res.wall_time_s,
        "mujoco_step_us": mj_step_us,
        "mujoco_step_calls": int(tm.number),
        "us_per_step": loop_ns / steps / 1e3,
        "real_time_factor_instrumented": float(m["real_time_factor"]),
        "parts": parts,
        "instrumentation": {
            "timed_wrapper_ns": wrap_ns,
            "proxy_property_ns": prop_ns,
            "timed_calls_per_step": n_wrapped,
            "estimated_us_per_step": instr_us,
            "note": "included in 'the rest' (the wrappers' own time) and, for the timer pair, in each part",
        },
        "time_to_autonomy_s": m.get("time_to_autonomy_s"),
    }


def cprofile_run(duration: float, top: int = 15) -> list[dict[str, Any]]:
    """cProfile over the loop only, the default (native) loop: enabled when ``simulate``
    has set up the native loop (after the robot load, IK and the constructors), disabled
    when it builds its result."""
    pr = cProfile.Profile()
    base_native = sim_mod._native_loop
    base_result = sim_mod.SimResult

    def start_native(*a: Any) -> Any:
        out = base_native(*a)
        pr.enable()
        return out

    def stop_result(*a: Any, **k: Any) -> Any:
        pr.disable()
        return base_result(*a, **k)

    with _Patched(_native_loop=start_native, SimResult=stop_result):
        _, res = scenarios.run_pick_and_place(fixtures=True, seed=0, duration_s=duration)
    steps = len(res.log)
    st = pstats.Stats(pr)
    rows = []
    total = sum(v[2] for v in st.stats.values())  # type: ignore[attr-defined]
    for (file, line, name), (cc, nc, tt, ct, _) in sorted(
        st.stats.items(),  # type: ignore[attr-defined]
        key=lambda kv: -kv[1][2],
    )[:top]:
        where = name if file == "~" else f"{os.path.basename(file)}:{line} {name}"
        rows.append(
            {
                "function": where,
                "calls_per_step": nc / steps,
                "tottime_us_per_step": tt / steps * 1e6,
                "share_of_profiled": tt / total,
                "cumtime_us_per_step": ct / steps * 1e6,
            }
        )
    return rows


# ---------------------------------------------------------------- 3. memory

_MEM_RUN = r"""
import json, resource, sys, time
def status():
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmSize", "VmHWM"):
                out[k] = int(v.split()[0])  # KiB
    return out
import numpy as np
import progauto
from progauto import scenarios
from progauto.operator import OperatorParams
from progauto.robot import load_robot
spec = load_robot()
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
st0 = status()
m, res = scenarios.run_pick_and_place(fixtures=True, seed=0, duration_s=float(sys.argv[1]))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
st1 = status()
print(json.dumps({"baseline_maxrss_kib": base, "peak_maxrss_kib": peak, "before": st0,
                  "after": st1, "steps": len(res.log), "signal_length": progauto.signal_length(),
                  "n_arm": int(spec.n_arm), "real_time_factor": m["real_time_factor"]}))
"""

_CTRL_RUN = r"""
import json, sys
def status():
    out = {}
    with open("/proc/self/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmSize"):
                out[k] = int(v.split()[0])  # KiB
    return out
import progauto
n = int(sys.argv[1])
p = progauto.Params()
keep = [progauto.Controller(p)]  # first one outside the delta (allocator warm-up)
s0 = status()
keep += [progauto.Controller(p) for _ in range(n)]
s1 = status()
print(json.dumps({"n": n, "before": s0, "after": s1,
                  "recording_capacity": p.recording_capacity, "max_segments": p.max_segments}))
"""


def memory(duration: float, n_ctrl: int = 100) -> dict[str, Any]:
    env = dict(os.environ)
    r = subprocess.run(
        [sys.executable, "-c", _MEM_RUN, str(duration)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    run = json.loads(r.stdout.strip().splitlines()[-1])
    steps = run["steps"]
    # VmHWM (this process's own peak): ru_maxrss of an exec'd child starts from the
    # parent's resident size at fork, so it overstates a small child's peak.
    # simulate's preallocated arrays: SignalLog rows + time, robot_p/q/v, person, torques,
    # controller torques, step dt, external wrench ((steps + 1) rows each).
    per_row = run["signal_length"] + 1 + 3 + 4 + 6 + 6 + 2 * run["n_arm"] + 1 + 6
    logs_mib = (steps + 1) * per_row * 8 / 2**20
    c = subprocess.run(
        [sys.executable, "-c", _CTRL_RUN, str(n_ctrl)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    cr = json.loads(c.stdout.strip().splitlines()[-1])
    n = cr["n"]
    rss_kib = (cr["after"]["VmRSS"] - cr["before"]["VmRSS"]) / n
    vm_kib = (cr["after"]["VmSize"] - cr["before"]["VmSize"]) / n
    formula = 2 * cr["recording_capacity"] * (8 + 24 + 32)
    return {
        "run": {
            "duration_s": duration,
            "steps": steps,
            "peak_rss_mib": run["after"]["VmHWM"] / 1024,
            "rss_after_imports_and_robot_mib": run["before"]["VmHWM"] / 1024,
            "growth_during_run_mib": (run["after"]["VmHWM"] - run["before"]["VmHWM"]) / 1024,
            "rss_at_end_mib": run["after"]["VmRSS"] / 1024,
            "ru_maxrss_mib": run["peak_maxrss_kib"] / 1024,
            "simulate_preallocated_logs_mib": logs_mib,
            "log_row_floats": per_row,
            "real_time_factor": run["real_time_factor"],
        },
        "controller": {
            "n": n,
            "rss_kib_per_controller": rss_kib,
            "vmsize_kib_per_controller": vm_kib,
            "recording_capacity": cr["recording_capacity"],
            "recording_bytes_formula": formula,
            "formula": "2 recordings x recording_capacity x (t 8 + p 24 + q 32 bytes)",
        },
    }


# ---------------------------------------------------------------- 4. Python worst case


#: Controller methods that change its state, besides the steps: replayed at their cycles.
_STATE_CALLS = (
    "start_teaching",
    "cue",
    "fit_pending",
    "set_null_space_posture",
    "set_torque_limits",
    "set_payload_tare",
    "start_autonomous",
    "discard",
    "stop",
    "resume",
    "load_skill_json",
    "load_skill",
)


class _Recorder:
    """Proxy controller that records every step_robot call's inputs and the loop's
    start_teaching / cue / fit_pending calls with the number of step calls before them."""

    def __init__(self, capacity: int) -> None:
        self.cap = capacity
        self.n = 0
        self.events: list[tuple[int, str, tuple[Any, ...], dict[str, Any]]] = []
        self.dt = np.zeros(capacity)
        self.p = np.zeros((capacity, 3))
        self.q = np.zeros((capacity, 4))
        self.f_h = np.zeros((capacity, 6))
        self.m = np.zeros((capacity, 7, 7))
        self.c = np.zeros((capacity, 7, 7))
        self.j = np.zeros((capacity, 6, 7))
        self.jd = np.zeros((capacity, 6, 7))
        self.qd = np.zeros((capacity, 7))
        self.tau = np.zeros((capacity, 7))
        self.q_joint = np.zeros((capacity, 7))
        self.params: Any = None
        self.has_q_joint = np.zeros(capacity, dtype=bool)

    def factory(self, real: Any) -> Callable[..., _ControllerProxy]:
        rec = self

        def make_ctrl(params: Any = None) -> _ControllerProxy:
            c = real(params)
            rec.params = c.params

            def step_robot(dt, p, q, f_h, m, cm, j, jd, qd, tau_out, q_joint=None):  # type: ignore[no-untyped-def]
                c.step_robot(dt, p, q, f_h, m, cm, j, jd, qd, tau_out, q_joint)
                k = rec.n
                if k < rec.cap:
                    rec.dt[k] = dt
                    rec.p[k], rec.q[k], rec.f_h[k] = p, q, f_h
                    rec.m[k], rec.c[k], rec.j[k], rec.jd[k], rec.qd[k] = m, cm, j, jd, qd
                    rec.tau[k] = tau_out
                    if q_joint is not None:
                        rec.q_joint[k] = q_joint
                        rec.has_q_joint[k] = True
                rec.n += 1

            px = _ControllerProxy(c, step_robot)

            def event(name: str) -> Callable[..., Any]:
                fn = getattr(c, name)

                def call(*a: Any, **kw: Any) -> Any:
                    rec.events.append((rec.n, name, a, kw))
                    return fn(*a, **kw)

                return call

            for name in _STATE_CALLS:
                if hasattr(c, name):
                    setattr(px, name, event(name))
            return px

        return make_ctrl


def python_worst_case(session_s: float, calls: int, robot_calls: int) -> dict[str, Any]:
    cap = int(round(session_s * 1000)) + 2
    rec = _Recorder(cap)
    t0 = time.perf_counter()
    # Recorded through the Python loop (its step_robot calls; the native loop makes them
    # inside one native call): the same session to the last bit.
    with _Patched(Controller=rec.factory(sim_mod.Controller), _native_loop=_python_loop):
        m, res = scenarios.run_pick_and_place(
            fixtures=True, seed=0, duration_s=session_s, operator=practised()
        )
    n = rec.n
    if n > cap:
        raise SystemExit(f"recorded {n} step calls, capacity {cap}")
    log_f_tau = res.log["f_tau"]  # one row per loop cycle; call 0 is the Idle step before
    params = rec.params
    # Task space once per cycle (outside any timing), as step_robot computes it.
    lam = np.zeros((n, 6, 6))
    cx = np.zeros((n, 6, 6))
    v = np.zeros((n, 6))
    for k in range(n):
        ts = progauto.task_space(rec.m[k], rec.c[k], rec.j[k], rec.jd[k], rec.qd[k], params)
        lam[k], cx[k], v[k] = ts.lambda_x, ts.c_x, ts.v
    setup_s = time.perf_counter() - t0
    by_call: dict[int, list[tuple[str, tuple[Any, ...], dict[str, Any]]]] = {}
    for k, name, a, kw in rec.events:
        by_call.setdefault(k, []).append((name, a, kw))
    print(
        f"python worst case: recorded a {session_s:g} s closed-loop session ({n} step calls, "
        f"{len(rec.events)} other state-changing calls: "
        + ", ".join(sorted({e[1] for e in rec.events}))
        + f") in {setup_s:.1f} s"
    )

    ctrl = progauto.Controller(params)
    pc = time.perf_counter_ns
    modes = {name: i for i, name in enumerate(progauto.MODES)}
    mode_before = np.zeros(n, dtype=np.int8)
    transition = np.zeros(n, dtype=bool)

    def events_at(k: int) -> None:
        for name, a, kw in by_call.get(k, ()):
            getattr(ctrl, name)(*a, **kw)

    replay_worst: list[float] = []

    def session_step(first: bool, out: np.ndarray, base: int) -> str:
        dts, P, Q, F = rec.dt, rec.p, rec.q, rec.f_h
        step = ctrl.step
        worst = 0.0
        for k in range(n):
            events_at(k)
            if first:
                mode_before[k] = modes[ctrl.mode]
                seg = ctrl.segment
            a, b, c, d, lk, ck = P[k], Q[k], v[k], F[k], lam[k], cx[k]
            dtk = dts[k]
            t0 = pc()
            r = step(dtk, a, b, c, d, lk, ck)
            t1 = pc()
            out[base + k] = t1 - t0
            if first:
                if k > 0:
                    worst = max(worst, float(np.max(np.abs(r.f_tau - log_f_tau[k - 1]))))
                transition[k] = (
                    modes[r.mode] != mode_before[k]
                    or r.segment != seg
                    or r.segment_ended
                    or r.autonomy_entered
                    or r.autonomy_left
                )
        events_at(n)
        if first:
            replay_worst.append(worst)
            if worst != 0.0:
                print(f"  WARNING: the replay's F_tau differs from the closed loop's by up to {worst:.3g} N")
        return ctrl.state_fingerprint()

    def run_step(total: int) -> tuple[np.ndarray, bool, float]:
        sessions = max(1, -(-total // n))  # ceil: at least `total` calls
        out = np.empty(sessions * n, dtype=np.int64)
        fps = []
        w0 = time.perf_counter()
        with common.GcPaused():
            for s in range(sessions):
                ctrl.reset()
                fps.append(session_step(s == 0, out, s * n))
        return out, len(set(fps)) == 1, time.perf_counter() - w0

    def run_robot(total: int) -> tuple[np.ndarray, float, float]:
        sessions = max(1, -(-total // n))  # ceil: at least `total` calls
        out = np.empty(sessions * n, dtype=np.int64)
        tau = np.zeros(7)
        dts, P, Q, F = rec.dt, rec.p, rec.q, rec.f_h
        M, C, J, JD, QD = rec.m, rec.c, rec.j, rec.jd, rec.qd
        QJ, HQ = rec.q_joint, rec.has_q_joint
        worst = 0.0
        w0 = time.perf_counter()
        with common.GcPaused():
            for s in range(sessions):
                ctrl.reset()
                step_robot = ctrl.step_robot
                for k in range(n):
                    events_at(k)
                    a, b, d, mk, ck, jk, jdk, qdk = P[k], Q[k], F[k], M[k], C[k], J[k], JD[k], QD[k]
                    qj = QJ[k] if HQ[k] else None
                    dtk = dts[k]
                    t0 = pc()
                    step_robot(dtk, a, b, d, mk, ck, jk, jdk, qdk, tau, qj)
                    t1 = pc()
                    out[s * n + k] = t1 - t0
                    if s == 0:
                        worst = max(worst, float(np.max(np.abs(tau - rec.tau[k]))))
                events_at(n)
        return out, worst, time.perf_counter() - w0

    overhead = common.timer_overhead_ns()
    # Warm-up: one short pass.
    run_step(min(n, 20_000))
    samples, identical, wall = run_step(calls)
    exact = replay_worst[-1] == 0.0  # session 1 of the timed run against the closed loop

    def stats_of(mask: np.ndarray | None, s: np.ndarray = samples) -> dict[str, float]:
        x = s if mask is None else s[mask]
        r = common.stats_us(x, overhead)
        r["p9999_us"] = float(np.percentile((np.asarray(x, float) - overhead) / 1e3, 99.99))
        return r

    sessions = samples.size // n
    idx_mode = np.tile(mode_before, sessions)
    idx_trans = np.tile(transition, sessions)
    subsets: dict[str, dict[str, float]] = {"all": stats_of(None)}
    for name, i in modes.items():
        mask = idx_mode == i
        if mask.any():
            subsets[name] = stats_of(mask)
    if idx_trans.any():
        subsets["transition cycles"] = stats_of(idx_trans)
    subsets["session 1"] = stats_of(np.arange(samples.size) < n)
    if sessions >= 3:
        subsets["sessions 2.."] = stats_of(np.arange(samples.size) >= n)
        mins = samples.reshape(sessions, n)[1:].min(axis=0)
        subsets[f"per-call min of {sessions - 1} sessions"] = stats_of(None, mins)
        g = mode_before == modes["Guided"]
        if g.any():
            subsets["  min, Guided"] = stats_of(g, mins)
    mix = {name: float(np.mean(mode_before == i)) for name, i in modes.items() if np.any(mode_before == i)}

    robot: dict[str, Any] | None = None
    if robot_calls > 0:
        rs, rworst, rwall = run_robot(robot_calls)
        rsess = rs.size // n
        robot = {
            "calls": int(rs.size),
            "wall_s": rwall,
            "largest_tau_difference_nm": rworst,
            "all": stats_of(None, rs),
        }
        if rsess >= 3:
            robot["per-call min"] = stats_of(None, rs.reshape(rsess, n)[1:].min(axis=0))
    return {
        "session_s": session_s,
        "calls_per_session": n,
        "sessions": sessions,
        "calls": int(samples.size),
        "wall_s": wall,
        "timer_overhead_ns": overhead,
        "sessions_identical_state": identical,
        "replay_exact": exact,
        "replay_largest_f_tau_difference_n": replay_worst[-1],
        "mode_mix": mix,
        "transition_cycles_per_session": int(transition.sum()),
        "events_per_session": len(rec.events),
        "event_kinds": {k: sum(1 for e in rec.events if e[1] == k) for k in sorted({e[1] for e in rec.events})},
        "subsets": subsets,
        "step_robot": robot,
        "damping_update_period": params.damping_update_period,
        "operator": "practised (timing_std = 0)",
        "time_to_autonomy_s": m.get("time_to_autonomy_s"),
        "autonomous_segment_ends": m.get("autonomous_segment_ends"),
    }


# ---------------------------------------------------------------- main


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=5, help="real-time-factor runs (default 5: the median is robust to one disturbed run on a shared VM)")
    ap.add_argument("--duration", type=float, default=30.0, help="s per run (default 30)")
    ap.add_argument(
        "--practised-duration",
        type=float,
        default=100.0,
        help="one more run with the practised operator, who reaches autonomy (default 100 s; 0: skip)",
    )
    ap.add_argument("--profile-duration", type=float, default=30.0, help="default 30 s")
    ap.add_argument("--cprofile-duration", type=float, default=10.0, help="default 10 s")
    ap.add_argument("--memory-duration", type=float, default=100.0, help="default 100 s")
    ap.add_argument("--wc-session", type=float, default=100.0, help="replayed session, s (default 100)")
    ap.add_argument("--wc-calls", type=int, default=1_000_000, help="timed step calls (default 10^6)")
    ap.add_argument(
        "--wc-robot-calls", type=int, default=1_000_000, help="timed step_robot calls (default 10^6; 0: skip)"
    )
    ap.add_argument(
        "--only",
        default="rtf,profile,memory,worst",
        help="comma-separated subset of rtf,profile,memory,worst",
    )
    ap.add_argument("--quick", action="store_true", help="tiny settings (a smoke test)")
    args = ap.parse_args()
    if args.quick:
        args.runs, args.duration, args.practised_duration = 1, 3.0, 3.0
        args.profile_duration, args.cprofile_duration, args.memory_duration = 3.0, 1.0, 5.0
        args.wc_session, args.wc_calls, args.wc_robot_calls = 3.0, 9_000, 9_000
    only = {s.strip() for s in args.only.split(",") if s.strip()}

    info = common.machine_info(["mujoco", "pin"])
    common.print_machine(info)
    data: dict[str, Any] = {"benchmark": "closed_loop", "machine": info}
    data["settings"] = {k: v for k, v in vars(args).items()}

    if "rtf" in only:
        data["rtf"] = rtf_runs(args.runs, args.duration)
        if args.practised_duration > 0:
            data["rtf_practised"] = rtf_runs(1, args.practised_duration, practised())
            rp = data["rtf_practised"]
            print(
                f"practised operator, {args.practised_duration:g} s (autonomy at "
                f"{rp['runs'][0]['time_to_autonomy_s']} s): {rp['rtf_median']:.1f}x real time\n"
            )
        r = data["rtf"]
        print(
            f"real-time factor over {args.runs} x {args.duration:g} s: median {r['rtf_median']:.1f}x "
            f"(min {r['rtf_min']:.1f}, max {r['rtf_max']:.1f}); goal >= {GOAL_RTF:g}x: "
            f"{'met' if r['met'] else 'NOT met'} (aim {AIM_RTF:g}x: {'met' if r['aim_met'] else 'not met'})\n"
        )
    if "profile" in only:
        pr = profile_run(args.profile_duration)
        pr["cprofile_top"] = cprofile_run(args.cprofile_duration)
        pr["cprofile_duration_s"] = args.cprofile_duration
        data["profile"] = pr
        rows = [
            [k, v["us_per_step"], v["share"] * 100, v["median_us"] or "", v["p99_us"] or "", v["max_us"] or ""]
            for k, v in pr["parts"].items()
        ]
        print(
            f"profile of one loop iteration ({pr['duration_s']:g} s run, {pr['us_per_step']:.1f} us per "
            f"step instrumented, {pr['real_time_factor_instrumented']:.1f}x real time):"
        )
        print(common.text_table(["part", "us/step", "share %", "median us", "p99 us", "max us"], rows))
        print(
            f"(instrumentation ~{pr['instrumentation']['estimated_us_per_step']:.2f} us per step, in the rest)\n"
        )
        print(f"cProfile, top by own time ({args.cprofile_duration:g} s run; cProfile slows Python calls):")
        print(
            common.text_table(
                ["function", "calls/step", "own us/step", "share %"],
                [
                    [r["function"][:70], r["calls_per_step"], r["tottime_us_per_step"], r["share_of_profiled"] * 100]
                    for r in pr["cprofile_top"]
                ],
            )
        )
        print()
    if "memory" in only:
        data["memory"] = memory(args.memory_duration)
        mr, mc = data["memory"]["run"], data["memory"]["controller"]
        print(
            f"memory: peak RSS of a {mr['duration_s']:g} s run {mr['peak_rss_mib']:.0f} MiB "
            f"({mr['rss_after_imports_and_robot_mib']:.0f} MiB after imports and robot load; "
            f"+{mr['growth_during_run_mib']:.0f} MiB during the run, of which the loop's preallocated "
            f"logs {mr['simulate_preallocated_logs_mib']:.0f} MiB)"
        )
        print(
            f"per controller: {mc['vmsize_kib_per_controller'] / 1024:.2f} MiB reserved (VmSize), "
            f"{mc['rss_kib_per_controller']:.0f} KiB resident at creation; recording buffers "
            f"{mc['formula']} = {mc['recording_bytes_formula'] / 2**20:.2f} MiB\n"
        )
    if "worst" in only:
        wc = python_worst_case(args.wc_session, args.wc_calls, args.wc_robot_calls)
        data["python_worst_case"] = wc
        rows = [
            [k, v["n"], v["median_us"], v["p99_us"], v["p999_us"], v["p9999_us"], v["max_us"]]
            for k, v in wc["subsets"].items()
        ]
        if wc["step_robot"]:
            for k in ("all", "per-call min"):
                if k in wc["step_robot"]:
                    v = wc["step_robot"][k]
                    rows.append(
                        [f"step_robot: {k}", v["n"], v["median_us"], v["p99_us"], v["p999_us"], v["p9999_us"], v["max_us"]]
                    )
        print(
            f"{wc['calls']} consecutive Controller.step calls from Python ({wc['sessions']} sessions of "
            f"{wc['session_s']:g} s, reset between; sessions identical: {wc['sessions_identical_state']}), "
            f"{wc['wall_s']:.1f} s wall"
        )
        print(common.text_table(["subset", "calls", "p50", "p99", "p99.9", "p99.99", "max (us)"], rows))
        print("mode mix: " + ", ".join(f"{k} {v * 100:.2f} %" for k, v in wc["mode_mix"].items()))
        print()
    data["load_average_at_end"] = common.load_average()
    md = markdown(data)
    jp, mp = common.write_results("closed_loop", data, md)
    print(f"wrote {jp} and {mp}")


def markdown(data: dict[str, Any]) -> str:
    info = data["machine"]
    md = "### Closed loop (`benches/bench_closed_loop.py`)\n\n" + common.machine_md(info) + "\n"
    if "rtf" in data:
        r = data["rtf"]
        md += common.md_table(
            ["run", "simulated s", "loop wall s", "us per step", "real-time factor"],
            [
                [i + 1, o["steps"] / 1000, o["loop_wall_s"], o["us_per_step"], o["real_time_factor"]]
                for i, o in enumerate(r["runs"])
            ],
        )
        md += (
            f"\n\nReal-time factor: median **{r['rtf_median']:.1f}x** (min {r['rtf_min']:.1f}, max "
            f"{r['rtf_max']:.1f}). Goal >= {GOAL_RTF:g}x: {'met' if r['met'] else '**not met**'}; aim "
            f"{AIM_RTF:g}x: {'met' if r['aim_met'] else 'not met'}.\n\n"
        )
    if "profile" in data:
        pr = data["profile"]
        md += common.md_table(
            ["part of one loop iteration", "us per step", "share %", "median us", "p99 us", "max us"],
            [
                [k, v["us_per_step"], v["share"] * 100, v["median_us"] or "", v["p99_us"] or "", v["max_us"] or ""]
                for k, v in pr["parts"].items()
            ],
        )
        md += "\n\n"
        if pr.get("mujoco_step_us"):
            us = pr["mujoco_step_us"]
            md += (
                f"MuJoCo's own time in `mj_step` (its `data.timer[mjTIMER_STEP]`, {pr['mujoco_step_calls']} steps): "
                f"**{us:.1f} us a step**, part of Plant.step above: with everything else free the loop "
                f"could run at most {1e3 / us:.0f}x real time on this machine.\n\n"
            )
    return md


if __name__ == "__main__":
    main()
