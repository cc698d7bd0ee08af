"""The paper's experiments as simulated scenarios (Sec. 3, Figs. 5-8).

* :func:`pick_and_place_task`: two segments between the feeder A and the container B
  (A to B carrying an object, placed with a 45 deg turn about the vertical; B back to A),
  separated by the person's cues, which also toggle the gripper.
* :func:`sync_task`: translation, pure rotation, translation (Fig. 8), and back.
* :func:`run_pick_and_place`, :func:`run_modification`, :func:`run_sync_comparison`: the
  runs behind ``progauto run ...``; each returns its metrics and writes ``metrics.json``,
  ``log.npz`` and a figure when given an output folder.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ._core import Params
from .metrics import modification_metrics, run_metrics
from .operator import Modification, OperatorParams, Segment, Task
from .robot import RobotSpec, load_robot
from .sim import SimConfig, SimResult, real_time_factor, simulate

__all__ = [
    "pick_and_place_task",
    "sync_task",
    "run_pick_and_place",
    "run_modification",
    "run_sync_comparison",
    "write_run",
]

#: Tool pointing down (180 deg about y), [w, x, y, z].
TOOL_DOWN = np.array([0.0, 0.0, 1.0, 0.0])


def _about_z(angle_rad: float, q: np.ndarray) -> np.ndarray:
    """Rotates the orientation ``q`` by ``angle_rad`` about the world z axis."""
    c, s = math.cos(angle_rad / 2), math.sin(angle_rad / 2)
    r = np.array([c, 0.0, 0.0, s])
    w1, x1, y1, z1 = r
    w2, x2, y2, z2 = q
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


#: Half the height of the shipped objects (m): the tool point is at the object's centre.
OBJECT_HALF_HEIGHT_M = 0.02
#: Objects are released this high above the container's floor (m), so that the person does
#: not press the held object into it at the segment's end.
RELEASE_CLEARANCE_M = 0.015


def _grasp_points(spec: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    """Tool-point positions for grasping on A (object resting on the feeder) and for
    releasing above B's floor."""
    a = spec.feeder_a if spec.feeder_a is not None else np.array([0.55, -0.25, 0.10])
    b = spec.container_b if spec.container_b is not None else np.array([0.55, 0.25, 0.10])
    grasp = a + np.array([0.0, 0.0, OBJECT_HALF_HEIGHT_M])
    place = b + np.array([0.0, 0.0, OBJECT_HALF_HEIGHT_M + RELEASE_CLEARANCE_M])
    return grasp, place


#: Planned duration (s) of each pick-and-place segment of the shipped person: the paper's
#: pace. Its Fig. 5 person ends the first demonstration at t_1 ~ 12 s, and takes 3 cycles
#: in 40 s with fixtures and 6 in 70 s without (Sec. 4): about 12 s a cycle, which two
#: 5.5 s segments and the dwells at A and B give. Until 2026-12-21 the shipped person took
#: 4.5 s segments (a 10 s cycle), a figure not taken from the paper; kappa's law (25)-(26)
#: integrates over time, so the pace sets the demonstrations to autonomy (README,
#: Results, has both).
PICK_AND_PLACE_SEGMENT_S = 5.5


def pick_and_place_task(
    spec: Optional[RobotSpec] = None,
    *,
    segment_duration_s: Optional[float] = None,
    lift_m: float = 0.15,
    place_turn_deg: float = 45.0,
) -> Task:
    """The paper's pick-and-place cycle: A -> B (lift, carry, lower, turning the object by
    ``place_turn_deg`` about the vertical), cue (release); B -> A, cue (grasp). Each
    segment is planned to take ``segment_duration_s`` (None:
    :data:`PICK_AND_PLACE_SEGMENT_S`)."""
    spec = spec if spec is not None else load_robot()
    if segment_duration_s is None:
        segment_duration_s = PICK_AND_PLACE_SEGMENT_S
    a, b = _grasp_points(spec)
    qa = TOOL_DOWN
    qb = _about_z(math.radians(place_turn_deg), TOOL_DOWN)
    up = np.array([0.0, 0.0, lift_m])
    d = b - a
    a_up = a + up + 0.2 * d
    b_up = b + up - 0.2 * d
    qm1 = _about_z(math.radians(place_turn_deg) * 0.2, TOOL_DOWN)
    qm2 = _about_z(math.radians(place_turn_deg) * 0.8, TOOL_DOWN)
    there = Segment(via=[(a, qa), (a_up, qm1), (b_up, qm2), (b, qb)], duration_s=segment_duration_s)
    back = Segment(via=[(b, qb), (b_up, qm2), (a_up, qm1), (a, qa)], duration_s=segment_duration_s)
    return Task([there, back])


def sync_task(
    spec: Optional[RobotSpec] = None,
    *,
    translation_m: float = 0.2,
    rotation_deg: float = 60.0,
    segment_duration_s: float = 6.0,
) -> Task:
    """Fig. 8: a translation, a pure rotation in place, a translation (one segment, via
    points passed at rest), then the way back as a second segment."""
    spec = spec if spec is not None else load_robot()
    a, b = _grasp_points(spec)
    mid = 0.5 * (a + b) + np.array([0.0, 0.0, 0.15])
    p0 = mid + np.array([0.0, -translation_m, 0.0])
    p1 = mid
    p2 = mid + np.array([0.0, translation_m, 0.0])
    q0 = TOOL_DOWN
    q1 = _about_z(math.radians(rotation_deg), TOOL_DOWN)
    fwd = Segment(
        via=[(p0, q0), (p1, q0), (p1, q1), (p2, q1)],
        duration_s=segment_duration_s,
        stop_at_via=True,
        via_fractions=[0.0, 1 / 3, 2 / 3, 1.0],
    )
    back = Segment(
        via=[(p2, q1), (p1, q1), (p1, q0), (p0, q0)],
        duration_s=segment_duration_s,
        stop_at_via=True,
        via_fractions=[0.0, 1 / 3, 2 / 3, 1.0],
    )
    return Task([fwd, back])


def write_run(result: SimResult, metrics: dict[str, Any], out: Path, *, figure: bool = True, title: str = "") -> None:
    """Writes ``metrics.json``, ``log.npz`` (every step-record signal at 1 kHz plus the
    robot's pose and the wrenches) and ``figure.png`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
    result.log.save(out / "log.npz", **result.arrays())
    if figure:
        from .figures import plot_run

        plot_run(result, out / "figure.png", title=title)


def run_pick_and_place(
    *,
    fixtures: bool = True,
    seed: int = 0,
    duration_s: float = 70.0,
    operator: Optional[OperatorParams] = None,
    robot: str | Path | RobotSpec | None = None,
    params: Optional[Params] = None,
    out: Optional[Path] = None,
    progress: bool = False,
    stop_after_autonomous_cycles: Optional[int] = None,
    segment_duration_s: Optional[float] = None,
) -> tuple[dict[str, Any], SimResult]:
    """Fig. 5 (with fixtures) or Fig. 7 (``fixtures=False``).

    ``segment_duration_s``: the person's planned duration of each of the two segments
    (:func:`pick_and_place_task`; None: :data:`PICK_AND_PLACE_SEGMENT_S`); with the dwell at A and B a task cycle lasts about
    2 x (this + 0.45) s. kappa's law (25)-(26) integrates over time, not over
    demonstrations, so the demonstrations to autonomy depend on this pace (README,
    Results: the paper's pace, 12 s cycles, gives its 3 demonstrations)."""
    spec = robot if isinstance(robot, RobotSpec) else load_robot(robot)
    prm = (params or Params()).replace(fixtures_enabled=fixtures)
    cfg = SimConfig(
        params=prm,
        operator=operator or OperatorParams(),
        seed=seed,
        duration_s=duration_s,
        robot=spec,
        stop_after_autonomous_cycles=stop_after_autonomous_cycles,
    )
    task = pick_and_place_task(spec, segment_duration_s=segment_duration_s)
    res = simulate(task, cfg, progress=progress, description=f"pick-and-place{'' if fixtures else ' (no fixtures)'}")
    m = run_metrics(res)
    m["scenario"] = "pick-and-place" if fixtures else "pick-and-place --no-fixtures"
    m["seed"] = seed
    m["real_time_factor"] = real_time_factor(res)
    if out is not None:
        write_run(res, m, out, title=m["scenario"])
    return m, res


def run_modification(
    *,
    seed: int = 0,
    duration_s: float = 150.0,
    operator: Optional[OperatorParams] = None,
    robot: str | Path | RobotSpec | None = None,
    params: Optional[Params] = None,
    out: Optional[Path] = None,
    progress: bool = False,
    offset_m: float = 0.08,
    from_cycle: int = 6,
) -> tuple[dict[str, Any], SimResult]:
    """Fig. 6: autonomy, then the person pushes the robot off segment A -> B (a new via
    point ``offset_m`` beside the learned path from cycle ``from_cycle`` on), guides the
    modified segment and lets go again; the segment is re-learned.

    The push is the subject here, so autonomy must come first: by default the person is
    a practised one who repeats their timing (``timing_std = 0``; every other operator
    parameter nominal). The nominal person (5 % timing variation) reaches autonomy too,
    later (README, Results); the practised one makes the push come at a known cycle.
    ``from_cycle`` 6 (the 7th cycle) puts the push at 77-93 s (seeds 0-4), near the
    paper's t ~ 74 s (Fig. 6); the default 150 s cover the modified cycle and the three to
    five after it."""
    spec = robot if isinstance(robot, RobotSpec) else load_robot(robot)
    task = pick_and_place_task(spec)
    seg = task.segments[0]
    mid = 0.5 * (seg.positions[1] + seg.positions[2]) + np.array([offset_m, 0.0, 0.0])
    qmid = seg.quaternions[1]
    mod = Modification(segment=0, from_cycle=from_cycle, via_point=(mid, qmid), insert_at=2, grab_after_s=1.0)
    cfg = SimConfig(
        params=params or Params(),
        operator=operator or replace(OperatorParams(), timing_std=0.0),
        seed=seed,
        duration_s=duration_s,
        robot=spec,
        modification=mod,
    )
    res = simulate(task, cfg, progress=progress, description="modification")
    m = run_metrics(res)
    m.update(modification_metrics(res, segment=0))
    m["scenario"] = "modification"
    m["seed"] = seed
    m["real_time_factor"] = real_time_factor(res)
    if out is not None:
        write_run(res, m, out, title="modification")
    return m, res


def position_only(params: Params) -> Params:
    """Fig. 8's position-only synchronisation: ``params`` with the orientation block of
    M in (8) set to zero."""
    return params.replace(sync_weights=list(params.m6)[:3] + [0.0, 0.0, 0.0])


def run_sync_comparison(
    *,
    seed: int = 0,
    duration_s: float = 70.0,
    operator: Optional[OperatorParams] = None,
    robot: str | Path | RobotSpec | None = None,
    params: Optional[Params] = None,
    out: Optional[Path] = None,
    progress: bool = False,
) -> tuple[dict[str, Any], dict[str, SimResult]]:
    """Fig. 8: position+orientation synchronisation against position-only (M with its
    orientation block set to zero), the person's timing varying between repetitions.

    The person is the nominal operator (5 % timing variation between repetitions); an
    earlier version used 20 % (``--timing-std 0.2``), where neither variant reaches
    autonomy (README, Results)."""
    spec = robot if isinstance(robot, RobotSpec) else load_robot(robot)
    task = sync_task(spec)
    base = params or Params()
    variants = {
        "position+orientation": base,
        "position-only": position_only(base),
    }
    op = operator or OperatorParams()
    metrics: dict[str, Any] = {"scenario": "sync-comparison", "seed": seed, "variants": {}}
    results: dict[str, SimResult] = {}
    for name, prm in variants.items():
        cfg = SimConfig(params=prm, operator=op, seed=seed, duration_s=duration_s, robot=spec, gripper_closed_at_start=False)
        res = simulate(task, cfg, progress=progress, description=f"sync {name}")
        m = run_metrics(res)
        m["real_time_factor"] = real_time_factor(res)
        metrics["variants"][name] = m
        results[name] = res
        if out is not None:
            write_run(res, m, out / name.replace("+", "_"), title=f"sync-comparison: {name}")
    if out is not None:
        from .figures import plot_sync_comparison

        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True) + "\n")
        plot_sync_comparison(results, out / "figure.png")
    return metrics, results
