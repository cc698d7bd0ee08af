"""Where the method works and where it does not: pick-and-place over operator seeds, over
the operator's timing variation, hand stiffness and yield time, and over the grip's
rotational stiffness, with and without fixtures.

``progauto sweep --seeds 10`` writes ``results.json`` and ``results.md`` (the tables the
README shows): median, min and max over the seeds of every point, never one chosen seed.
Runs are spread over the machine's cores (one process per run).
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional

import numpy as np

from .operator import OperatorParams

__all__ = ["run_sweep", "summarise"]

#: Hand stiffness (N/m) and yield time (s) grid of the sweep (at TIMING_GRID_STD).
STIFFNESS_N_PER_M = (100.0, 200.0, 300.0, 400.0)
YIELD_TIME_S = (0.1, 0.2, 0.4)
#: The person's repetition-to-repetition timing variation (log-std of a segment's
#: duration), the factor that decides most: 0.05 is the nominal operator.
TIMING_STD = (0.0, 0.01, 0.02, 0.05)
#: Timing variation at which the stiffness x yield grid is run.
TIMING_GRID_STD = 0.0
#: The grip's rotational stiffness (N m/rad): the nominal 3 and firmer grips, run with
#: the practised operator (timing variation TIMING_GRID_STD), with and without fixtures.
ROT_STIFFNESS_NM_PER_RAD = (3.0, 10.0, 30.0)
#: The nominal grip rotational stiffness (OperatorParams' default).
_ROT_NOMINAL = OperatorParams().hand_rot_stiffness_Nm_per_rad

_KEYS = (
    "demonstrations_to_autonomy",
    "time_to_autonomy_s",
    "human_effort_to_autonomy_Ns",
    "human_effort_Ns",
    "rms_tracking_error_m",
    "rms_orientation_error_rad",
    "final_position_error_m",
    "energy_balance_max_J",
    "energy_balance_with_unmodelled_J",
    "peak_feedforward_N",
    "peak_feedforward_Nm",
    "tank_min_J",
    "tank_max_J",
    "real_time_factor",
)


_Job = tuple[bool, int, float, float, float, float, float, Optional[float]]


def _one(job: _Job) -> dict[str, Any]:
    from .operator import OperatorParams
    from .scenarios import run_pick_and_place

    fixtures, seed, k_h, t_y, timing, duration, k_rot, segment_s = job
    op = replace(
        OperatorParams(),
        hand_stiffness_N_per_m=k_h,
        yield_time_s=t_y,
        timing_std=timing,
        hand_rot_stiffness_Nm_per_rad=k_rot,
    )
    m, _ = run_pick_and_place(fixtures=fixtures, seed=seed, duration_s=duration, operator=op, segment_duration_s=segment_s)
    return {
        "segment_duration_s": segment_s,
        "fixtures": fixtures,
        "seed": seed,
        "hand_stiffness": k_h,
        "yield_time": t_y,
        "timing_std": timing,
        "hand_rot_stiffness": k_rot,
        **{k: m.get(k) for k in _KEYS},
    }


def summarise(rows: list[dict[str, Any]], key: str) -> dict[str, Any]:
    """Median, min, max of ``key`` over rows; runs that never reached autonomy count as
    'not reached' (reported as a count, not hidden in the median)."""
    vals = [r[key] for r in rows if r.get(key) is not None]
    out: dict[str, Any] = {"n": len(rows), "reached": len(vals)}
    if vals:
        out.update(median=float(np.median(vals)), min=float(np.min(vals)), max=float(np.max(vals)))
    return out


def _fmt(s: dict[str, Any], scale: float = 1.0, digits: int = 1) -> str:
    if s["n"] == 0:
        return "not run"
    if not s.get("reached"):
        return f"none of {s['n']}"
    txt = f"{s['median'] * scale:.{digits}f} [{s['min'] * scale:.{digits}f}, {s['max'] * scale:.{digits}f}]"
    if s["reached"] < s["n"]:
        txt += f" ({s['reached']}/{s['n']})"
    return txt


def _jobs(seeds: int, duration_s: float, segment_duration_s: Optional[float] = None) -> list[_Job]:
    """Every run of the sweep: (fixtures, seed, hand stiffness, yield time, timing
    variation, duration, grip rotational stiffness, the person's segment duration)."""
    jobs: list[_Job] = []
    nominal_timing = 0.05
    rot = _ROT_NOMINAL
    seg = segment_duration_s
    for fixtures in (True, False):
        for s in range(seeds):
            jobs.append((fixtures, s, 200.0, 0.2, nominal_timing, duration_s, rot, seg))
    for timing in TIMING_STD:
        if timing == nominal_timing:
            continue
        # Without fixtures only at the two ends (the loop diverges there anyway).
        for fixtures in (True, False) if timing == 0.0 else (True,):
            for s in range(seeds):
                jobs.append((fixtures, s, 200.0, 0.2, timing, duration_s, rot, seg))
    for k_h in STIFFNESS_N_PER_M:
        for t_y in YIELD_TIME_S:
            if (k_h, t_y) == (200.0, 0.2):
                continue
            for s in range(min(seeds, 3)):
                jobs.append((True, s, k_h, t_y, TIMING_GRID_STD, duration_s, rot, seg))
    for k_rot in ROT_STIFFNESS_NM_PER_RAD:
        if k_rot == _ROT_NOMINAL:
            continue  # the practised operator's rows above
        for fixtures in (True, False):
            for s in range(min(seeds, 5)):
                jobs.append((fixtures, s, 200.0, 0.2, TIMING_GRID_STD, duration_s, k_rot, seg))
    return jobs


def run_sweep(
    *,
    out: Path,
    seeds: int = 10,
    duration_s: float = 70.0,
    progress: bool = True,
    workers: Optional[int] = None,
    segment_duration_s: Optional[float] = None,
) -> dict[str, Any]:
    """Runs the sweep and writes ``results.json`` and ``results.md`` into ``out``.

    ``segment_duration_s``: the person's pace for every run (None: the scenario's,
    :data:`progauto.scenarios.PICK_AND_PLACE_SEGMENT_S`)."""
    jobs = _jobs(seeds, duration_s, segment_duration_s)
    rows: list[dict[str, Any]] = []
    n_workers = workers or max(1, (os.cpu_count() or 1))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="sweep", unit="run")
    with ProcessPoolExecutor(max_workers=n_workers) as ex:
        for r in ex.map(_one, jobs):
            rows.append(r)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(rows, indent=1) + "\n")
    md = _tables(rows, seeds, segment_duration_s)
    (out / "results.md").write_text(md)
    print(md)
    return {"rows": rows, "markdown": md}


def _metric_table(rows: list[dict[str, Any]], title: str) -> list[str]:
    lines = [title, "", "| metric | with fixtures | without fixtures |", "|---|---|---|"]
    spec = [
        ("demonstrations to autonomy", "demonstrations_to_autonomy", 1.0, 0),
        ("time to autonomy (s)", "time_to_autonomy_s", 1.0, 1),
        ("human effort to autonomy (N s)", "human_effort_to_autonomy_Ns", 1.0, 0),
        ("human effort, whole run (N s)", "human_effort_Ns", 1.0, 0),
        ("RMS tracking error (mm)", "rms_tracking_error_m", 1000.0, 2),
        ("RMS orientation error (mrad)", "rms_orientation_error_rad", 1000.0, 1),
        ("robot's final position error after autonomy (mm)", "final_position_error_m", 1000.0, 2),
        ("energy balance, sum of positive residuals (J)", "energy_balance_max_J", 1.0, 4),
        ("the same, the gripper's wrench counted (J)", "energy_balance_with_unmodelled_J", 1.0, 4),
        ("peak feedforward force (N)", "peak_feedforward_N", 1.0, 1),
        ("peak feedforward torque (N m)", "peak_feedforward_Nm", 1.0, 2),
        ("tank level min (J)", "tank_min_J", 1.0, 3),
        ("tank level max (J)", "tank_max_J", 1.0, 3),
        ("simulated / wall time", "real_time_factor", 1.0, 1),
    ]
    for label, key, scale, digits in spec:
        cells = [_fmt(summarise([r for r in rows if r["fixtures"] == f], key), scale, digits) for f in (True, False)]
        lines.append(f"| {label} | {cells[0]} | {cells[1]} |")
    return lines


def _tables(rows: list[dict[str, Any]], seeds: int, segment_duration_s: Optional[float] = None) -> str:
    def pick(k_h: float, t_y: float, timing: float, k_rot: float = _ROT_NOMINAL) -> list[dict[str, Any]]:
        return [
            r
            for r in rows
            if r["hand_stiffness"] == k_h
            and r["yield_time"] == t_y
            and abs(r.get("timing_std", 0.05) - timing) < 1e-12
            and r.get("hand_rot_stiffness", _ROT_NOMINAL) == k_rot
        ]

    from .scenarios import PICK_AND_PLACE_SEGMENT_S

    pace = (
        f"the scenario's default ({PICK_AND_PLACE_SEGMENT_S:g} s segments)"
        if segment_duration_s is None
        else f"segments of {segment_duration_s:g} s (`--segment-duration`)"
    )
    lines = [f"The person's pace: {pace}.", ""]
    lines += _metric_table(
        pick(200.0, 0.2, 0.05),
        f"Nominal operator (hand stiffness 200 N/m, yield time 0.2 s, timing variation 5 %), {seeds} seeds: median [min, max]",
    )
    lines += [""]
    lines += _metric_table(
        pick(200.0, 0.2, 0.0),
        f"Operator who repeats their timing (timing variation 0, otherwise nominal), {seeds} seeds: median [min, max]",
    )
    lines += [
        "",
        "Demonstrations to autonomy against the operator's timing variation (hand 200 N/m, yield 0.2 s; median [min, max] over the seeds that reached it, (reached/seeds)):",
        "",
        "| timing variation | with fixtures | without fixtures |",
        "|---|---|---|",
    ]
    for timing in TIMING_STD:
        sel = pick(200.0, 0.2, timing)
        cells = [_fmt(summarise([r for r in sel if r["fixtures"] == f], "demonstrations_to_autonomy"), 1.0, 0) for f in (True, False)]
        lines.append(f"| {timing * 100:g} % | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        f"Demonstrations to autonomy with fixtures over hand stiffness x yield time (timing variation {TIMING_GRID_STD * 100:g} %; 'none of n' = not within the run):",
        "",
        "| hand stiffness (N/m) | " + " | ".join(f"yield {t:g} s" for t in YIELD_TIME_S) + " |",
        "|---|" + "---|" * len(YIELD_TIME_S),
    ]
    for k_h in STIFFNESS_N_PER_M:
        cells = []
        for t_y in YIELD_TIME_S:
            sel = [r for r in pick(k_h, t_y, TIMING_GRID_STD) if r["fixtures"]]
            cells.append(_fmt(summarise(sel, "demonstrations_to_autonomy"), 1.0, 0))
        lines.append(f"| {k_h:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Demonstrations to autonomy against the grip's rotational stiffness (hand 200 N/m, yield 0.2 s, timing variation {TIMING_GRID_STD * 100:g} %; {_ROT_NOMINAL:g} N m/rad is the nominal; up to 5 seeds for the others):",
        "",
        "| grip rotational stiffness (N m/rad) | with fixtures | without fixtures |",
        "|---|---|---|",
    ]
    for k_rot in ROT_STIFFNESS_NM_PER_RAD:
        sel = pick(200.0, 0.2, TIMING_GRID_STD, k_rot)
        cells = [_fmt(summarise([r for r in sel if r["fixtures"] == f], "demonstrations_to_autonomy"), 1.0, 0) for f in (True, False)]
        lines.append(f"| {k_rot:g} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"
