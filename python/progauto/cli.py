"""``progauto``: run the paper's experiments in simulation.

::

    progauto demo [--out DIR]                     pick-and-place with and without fixtures
    progauto run pick-and-place [--no-fixtures]   Fig. 5 (Fig. 7 without fixtures)
    progauto run modification                     Fig. 6
    progauto run sync-comparison                  Fig. 8
    progauto sweep                                hand stiffness x yield time, several seeds

Every run accepts ``--seed``, ``--out DIR``, ``--robot PATH`` (any MJCF arm with a site
named by ``--ee-site``), ``--duration`` and the operator's parameters
(``--hand-stiffness``, ``--hand-damping``, ``--hand-rot-stiffness``, ``--yield-time``,
``--via-noise``, ``--timing-std``; not the sweep: ``--least-jerk-via-times``);
pick-and-place and demo also ``--segment-duration`` (the person's pace). The demo and the modification keep
their practised person (timing variation 0) unless ``--timing-std`` is given. Each writes ``metrics.json``, ``log.npz`` and ``figure.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional, Sequence

__all__ = ["main"]


def _operator(args: argparse.Namespace) -> Any:
    from .operator import OperatorParams

    op = OperatorParams()
    changes: dict[str, Any] = {}
    if args.hand_stiffness is not None:
        changes["hand_stiffness_N_per_m"] = args.hand_stiffness
    if args.hand_damping is not None:
        changes["hand_damping_Ns_per_m"] = args.hand_damping
    if args.hand_rot_stiffness is not None:
        changes["hand_rot_stiffness_Nm_per_rad"] = args.hand_rot_stiffness
    if args.yield_time is not None:
        changes["yield_time_s"] = args.yield_time
    if args.via_noise is not None:
        changes["via_noise_m"] = args.via_noise
    if args.timing_std is not None:
        changes["timing_std"] = args.timing_std
    if getattr(args, "least_jerk_via_times", False):
        changes["least_jerk_via_times"] = True
    return replace(op, **changes) if changes else op


def _practised_operator(args: argparse.Namespace) -> Any:
    """The operator of the demo and the modification: a practised person (timing
    variation 0, as ``scenarios.run_modification`` defaults to) unless ``--timing-std``
    is given; the other operator options apply either way."""
    op = _operator(args)
    return op if args.timing_std is not None else replace(op, timing_std=0.0)


def _common(p: argparse.ArgumentParser, *, duration: float) -> None:
    p.add_argument("--seed", type=int, default=0, help="operator seed (path noise, timing); default 0")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: runs/<scenario>)")
    p.add_argument("--robot", type=Path, default=None, help="MJCF of the arm/scene (default: the shipped LWR4+ scene)")
    p.add_argument("--ee-site", default="ee", help="end-effector site of the MJCF (default: ee)")
    p.add_argument("--duration", type=float, default=duration, help=f"simulated seconds (default {duration:g})")
    p.add_argument("--hand-stiffness", type=float, default=None, help="operator hand stiffness, N/m (default 200)")
    p.add_argument("--hand-damping", type=float, default=None, help="operator hand damping, N s/m (default 25)")
    p.add_argument(
        "--hand-rot-stiffness", type=float, default=None, help="operator grip rotational stiffness, N m/rad (default 3)"
    )
    p.add_argument("--yield-time", type=float, default=None, help="operator yield time constant, s (default 0.2)")
    p.add_argument("--via-noise", type=float, default=None, help="operator path noise per via point, m (default 0.01)")
    p.add_argument("--timing-std", type=float, default=None, help="operator timing variation (log-std), default 0.05")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figure", action="store_true", help="skip the figure")


def _segment_seconds(text: str) -> float:
    """``--segment-duration``: a duration in (0, SEGMENT_DURATION_MAX_S] s (the range of
    ``Segment.duration_s``), checked when the arguments are read, so that the message
    names the flag."""
    from .operator import SEGMENT_DURATION_MAX_S

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (0.0 < v <= SEGMENT_DURATION_MAX_S):
        raise argparse.ArgumentTypeError(f"{v:g} s is out of range: allowed (0, {SEGMENT_DURATION_MAX_S:g}]")
    return v


def _segment_duration(p: argparse.ArgumentParser) -> None:
    # The default is the scenario's (scenarios.PICK_AND_PLACE_SEGMENT_S, 5.5 s); not
    # imported here, so that parsing the command line does not load MuJoCo.
    p.add_argument(
        "--segment-duration",
        type=_segment_seconds,
        default=None,
        help="the person's planned duration of each segment, s (default 5.5, the paper's 12 s task cycle; 4.5 "
        "gives a 10 s cycle)",
    )


def _check_robot(args: argparse.Namespace) -> Any:
    """Loads the robot once up front (with ``--ee-site``) so that a bad MJCF is a clear
    error, not a traceback; the scenarios run on this RobotSpec."""
    from .robot import load_robot

    if args.robot is None:
        return None
    return load_robot(args.robot, ee_site=args.ee_site)


def _summary(m: dict[str, Any]) -> str:
    keys = [
        "demonstrations_to_autonomy",
        "time_to_autonomy_s",
        "rms_tracking_error_m",
        "human_effort_Ns",
        "tank_min_J",
        "tank_max_J",
        "final_position_error_m",
        "energy_balance_max_J",
        "energy_balance_with_unmodelled_J",
        "observer_debit_J",
        "peak_feedforward_N",
        "peak_feedforward_Nm",
        "real_time_factor",
    ]
    out = []
    for k in keys:
        v = m.get(k)
        out.append(f"  {k:30s} {v:.4g}" if isinstance(v, float) else f"  {k:30s} {v}")
    return "\n".join(out)


def _run(args: argparse.Namespace) -> int:
    from . import scenarios

    robot = _check_robot(args)
    op = _operator(args)
    progress = not args.no_progress
    name = args.scenario
    out = args.out or Path("runs") / (name + ("-no-fixtures" if getattr(args, "no_fixtures", False) else ""))
    if name == "pick-and-place":
        m, res = scenarios.run_pick_and_place(
            fixtures=not args.no_fixtures, seed=args.seed, duration_s=args.duration, operator=op, robot=robot, progress=progress,
            segment_duration_s=args.segment_duration,
        )
        scenarios.write_run(res, m, out, figure=not args.no_figure, title=m["scenario"])
        print(f"{m['scenario']} (seed {args.seed}) -> {out}")
        print(_summary(m))
    elif name == "modification":
        m, res = scenarios.run_modification(
            seed=args.seed, duration_s=args.duration, operator=_practised_operator(args), robot=robot, progress=progress
        )
        scenarios.write_run(res, m, out, figure=not args.no_figure, title="modification")
        print(f"modification (seed {args.seed}) -> {out}")
        print(_summary(m))
        for k in ("push_start_s", "kappa_below_half_after_s", "fixture_penetrated", "fixture_reentered", "relearned", "relearned_path_max_deviation_m"):
            print(f"  {k:30s} {m.get(k)}")
    elif name == "sync-comparison":
        metrics, _ = scenarios.run_sync_comparison(
            seed=args.seed, duration_s=args.duration, operator=None if op == _operator_default() else op, robot=robot, out=out, progress=progress
        )
        print(f"sync-comparison (seed {args.seed}) -> {out}")
        for v, m in metrics["variants"].items():
            print(f"[{v}]")
            print(_summary(m))
            print(f"  {'rms_orientation_error_rad':30s} {m['rms_orientation_error_rad']:.4g}")
    return 0


def _operator_default() -> Any:
    from .operator import OperatorParams

    return OperatorParams()


def _demo(args: argparse.Namespace) -> int:
    from . import scenarios
    from .figures import plot_comparison

    robot = _check_robot(args)
    # The demo's person repeats their timing (a practised operator); the nominal one,
    # with 5 % variation, takes longer (README, Results).
    op = _practised_operator(args)
    out: Path = args.out or Path("runs") / "demo"
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    table = []
    for fixtures in (True, False):
        label = "with fixtures" if fixtures else "without fixtures"
        m, res = scenarios.run_pick_and_place(
            fixtures=fixtures, seed=args.seed, duration_s=args.duration, operator=op, robot=robot, progress=not args.no_progress,
            segment_duration_s=args.segment_duration,
        )
        sub = out / ("fixtures" if fixtures else "no-fixtures")
        scenarios.write_run(res, m, sub, figure=not args.no_figure, title=m["scenario"])
        results[label] = res
        table.append((label, m))
    plot_comparison(results, out / "comparison.png")
    rows = [
        ("demonstrations to autonomy", "demonstrations_to_autonomy", "{}"),
        ("time to autonomy (s)", "time_to_autonomy_s", "{:.1f}"),
        ("human effort to autonomy (N s)", "human_effort_to_autonomy_Ns", "{:.0f}"),
        ("human effort, whole run (N s)", "human_effort_Ns", "{:.0f}"),
        ("RMS tracking error (mm)", "rms_tracking_error_m", "{:.2f}"),
        ("robot's final position error (mm)", "final_position_error_m", "{:.2f}"),
        ("energy balance, sum of positive residuals (J)", "energy_balance_max_J", "{:.4f}"),
        ("the same, the gripper's wrench counted (J)", "energy_balance_with_unmodelled_J", "{:.4f}"),
        ("taken from the tank by the passivity observer (J)", "observer_debit_J", "{:.4f}"),
        ("peak feedforward (N / Nm)", None, None),
        ("simulated / wall time", "real_time_factor", "{:.1f}x"),
    ]
    lines = ["| metric | with fixtures | without fixtures |", "|---|---|---|"]
    for label, key, fmt in rows:
        cells = []
        for _, m in table:
            if key is None:
                cells.append(f"{m['peak_feedforward_N']:.1f} / {m['peak_feedforward_Nm']:.2f}")
                continue
            v = m.get(key)
            if v is None:
                cells.append("not reached")
            else:
                v = v * 1000 if key.endswith("_m") else v
                cells.append(fmt.format(v))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    md = "\n".join(lines) + "\n"
    (out / "comparison.md").write_text(md)
    (out / "metrics.json").write_text(json.dumps({k: m for k, m in table}, indent=2, sort_keys=True) + "\n")
    print(f"demo (seed {args.seed}) -> {out}")
    print(md)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep

    run_sweep(
        out=args.out or Path("runs") / "sweep",
        seeds=args.seeds,
        duration_s=args.duration,
        progress=not args.no_progress,
        segment_duration_s=args.segment_duration,
    )
    return 0


def _via_timing(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--least-jerk-via-times",
        action="store_true",
        help="the operator passes via points at the times of least jerk (OperatorParams.least_jerk_via_times; default: by path length)",
    )


def _version() -> str:
    """``progauto X (mujoco Y, pin Z, numpy W)``: the installed distributions' versions,
    read from their metadata (importing MuJoCo or Pinocchio at parse time would be slow)."""
    from importlib import metadata

    from . import __version__

    def dist(name: str) -> str:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            return "not installed"

    return f"progauto {__version__} (" + ", ".join(f"{d} {dist(d)}" for d in ("mujoco", "pin", "numpy")) + ")"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="progauto", description="Progressive automation in simulation (MuJoCo + Pinocchio + progauto core).")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="pick-and-place with and without fixtures, side by side (a practised operator: --timing-std 0 unless given)")
    _common(d, duration=90.0)
    _segment_duration(d)
    _via_timing(d)
    r = sub.add_parser("run", help="one scenario")
    rs = r.add_subparsers(dest="scenario", required=True)
    pp = rs.add_parser("pick-and-place", help="Fig. 5 (Fig. 7 with --no-fixtures)")
    _common(pp, duration=70.0)
    _segment_duration(pp)
    _via_timing(pp)
    pp.add_argument("--no-fixtures", action="store_true", help="switch the virtual fixtures off (Fig. 7)")
    mo = rs.add_parser("modification", help="Fig. 6: a push during autonomy modifies a segment")
    _common(mo, duration=150.0)
    _via_timing(mo)
    sy = rs.add_parser("sync-comparison", help="Fig. 8: position+orientation vs position-only synchronisation")
    _common(sy, duration=70.0)
    _via_timing(sy)
    sw = sub.add_parser("sweep", help="seeds x hand stiffness x yield time (writes results.json and a table)")
    _common(sw, duration=70.0)
    sw.add_argument("--seeds", type=int, default=10, help="operator seeds per point (default 10)")
    _segment_duration(sw)
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    from .errors import ProgautoError
    from .operator import OperatorParamError
    from .robot import RobotModelError

    args = build_parser().parse_args(argv)
    try:
        if args.command == "demo":
            return _demo(args)
        if args.command == "run":
            return _run(args)
        if args.command == "sweep":
            return _sweep(args)
    except (RobotModelError, OperatorParamError, ProgautoError) as e:
        print(f"progauto: error: {e}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
