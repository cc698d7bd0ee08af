"""The closed loop (MuJoCo + Pinocchio + core + simulated person): outputs, metrics and
clear errors before a run starts."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import progauto as pa
from progauto import scenarios
from progauto.robot import ARM6_XML, RobotModelError
from progauto.sim import SimConfig, simulate

METRIC_KEYS = [
    "demonstrations_to_autonomy",
    "time_to_autonomy_s",
    "rms_tracking_error_m",
    "max_tracking_error_m",
    "rms_orientation_error_rad",
    "human_effort_Ns",
    "tank_min_J",
    "tank_max_J",
    "final_position_error_m",
    "final_orientation_error_rad",
    "energy_balance_max_J",
    "peak_feedforward_N",
    "peak_feedforward_Nm",
]


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "progauto.cli", *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("pp")
    m, res = scenarios.run_pick_and_place(fixtures=True, seed=3, duration_s=14.0)
    scenarios.write_run(res, m, out, figure=True, title="test")
    return m, out


def test_run_writes_metrics_log_and_figure(short_run: tuple[dict, Path]) -> None:
    m, out = short_run
    saved = json.loads((out / "metrics.json").read_text())
    for k in METRIC_KEYS:
        assert k in saved, k
    log = np.load(out / "log.npz")
    n = len(log["t"])
    assert n == 14000
    # Every signal of the step record, at 1 kHz.
    for name, width in pa.SIGNALS:
        arr = log[name]
        assert arr.shape[0] == n, name
        assert (arr.ndim == 1 and width == 1) or arr.shape[1] == width, name
    assert np.allclose(np.diff(log["t"]), 0.001)
    assert (out / "figure.png").stat().st_size > 10_000


def test_short_run_is_passive_and_smooth(short_run: tuple[dict, Path]) -> None:
    m, _ = short_run
    # Issue bounds: energy residual at discretisation level, no feedforward spikes.
    assert m["energy_balance_max_J"] <= 0.01, m["energy_balance_max_J"]
    assert m["peak_feedforward_N"] < 20.0
    assert m["peak_feedforward_Nm"] < 2.0
    assert 0.0 <= m["tank_min_J"] <= m["tank_max_J"] <= pa.Params().x_bar
    assert m["cue_errors"] == 0
    # The run records which dynamics path computed the controller's model (the pip build
    # has the native one; tests/test_robot.py).
    assert m["dynamics_path"] == "native"
    # ... and which loop ran it (the native loop by default where it applies;
    # tests/test_native_loop.py).
    assert m["loop_path"] == "native"
    # Guided after the first cycle: the DMP exists and the person stayed in the fixture.
    assert m["fits"] >= 2
    assert m["max_tracking_error_m"] < pa.Params().r_bar


def test_energy_residuals_catch_an_unaccounted_wrench(short_run: tuple[dict, Path]) -> None:
    """The energy metric can fail: leaving the person's wrench out of F_ext makes the
    person's work look like energy created by the controller."""
    from progauto.metrics import energy_residuals

    m, res = scenarios.run_pick_and_place(fixtures=True, seed=3, duration_s=6.0)
    r, keep = energy_residuals(res)
    honest = float(np.clip(r[keep], 0, None).sum())
    res.external_wrench[:] = 0.0
    r2, keep2 = energy_residuals(res)
    broken = float(np.clip(r2[keep2], 0, None).sum())
    assert broken > 10 * max(honest, 1e-4), (honest, broken)


def test_other_arm_loads_and_runs() -> None:
    m, res = scenarios.run_pick_and_place(robot=str(ARM6_XML), duration_s=4.0)
    assert res.spec.n_arm == 6
    assert np.isfinite(res.robot_p).all()
    assert m["energy_balance_max_J"] <= 0.01
    # The 6-DoF arm has nothing beyond its joints: Pinocchio's model explains every
    # generalised force MuJoCo applied, to rounding (the person pushes it meanwhile).
    assert np.abs(res.person_wrench).max() > 1.0
    assert m["peak_unmodelled_N"] < 1e-6 and m["peak_unmodelled_Nm"] < 1e-6, (m["peak_unmodelled_N"], m["peak_unmodelled_Nm"])


def test_the_unmodelled_wrench_can_be_skipped() -> None:
    from progauto.metrics import run_metrics
    from progauto.robot import load_robot
    from progauto.sim import SimConfig, simulate

    spec = load_robot(None)
    cfg = SimConfig(params=pa.Params(), seed=0, duration_s=2.0, robot=spec, unmodelled_wrench=False)
    res = simulate(scenarios.pick_and_place_task(spec), cfg)
    assert res.unmodelled_wrench.shape == (2000, 6)
    assert not res.unmodelled_wrench.any()
    m = run_metrics(res)
    assert m["energy_balance_with_unmodelled_J"] is None and m["peak_unmodelled_N"] is None
    assert m["energy_balance_max_J"] is not None


def test_the_unmodelled_wrench_is_the_grippers(short_run: tuple[dict, Path]) -> None:
    """On the LWR4+ the model locks the gripper's fingers; in MuJoCo they are a position
    servo that the gripper's toggles (and, less, the arm's motion) move. Their reaction on
    the wrist is what the model leaves unexplained: largest just after a toggle, small
    while the fingers rest. Measured, seed 3, 14 s, with the 5000 N/m finger servo:
    0.048 N at most, 3 ms after the toggle at 13.07 s; away from the toggles median
    1.1e-5 N, at most 7.7e-4 N. (With the earlier 200 N/m servo 0.98 N after the first
    toggle, which is why the servo was stiffened: README, What changed.)"""
    m, out = short_run
    log = np.load(out / "log.npz")
    um = np.linalg.norm(log["unmodelled_wrench"][:, :3], axis=1)
    grip = log["gripper_closed"]
    toggles = np.flatnonzero(np.diff(grip) != 0)
    assert toggles.size >= 1
    near = max(um[j : j + 300].max() for j in toggles)
    assert near > 0.01, near
    assert um.max() == near  # the largest comes right after a toggle
    # Away from every toggle, the fingers settled: far smaller than at the toggle.
    away = np.ones(len(um), dtype=bool)
    for j in toggles:
        away[max(0, j - 50) : j + 1000] = False
    away[:1000] = False
    assert um[away].size > 1000
    assert np.median(um[away]) < 0.1 * near, (np.median(um[away]), near)


def test_cli_missing_robot_file_is_a_clear_error(tmp_path: Path) -> None:
    r = _cli("run", "pick-and-place", "--robot", str(tmp_path / "nope.xml"), "--duration", "1", "--no-progress")
    assert r.returncode == 2
    assert "nope.xml" in r.stderr and "Traceback" not in r.stderr


def test_cli_malformed_mjcf_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    r = _cli("run", "pick-and-place", "--robot", str(bad), "--duration", "1", "--no-progress")
    assert r.returncode == 2
    assert "bad.xml" in r.stderr and "Traceback" not in r.stderr


def test_cli_robot_without_site_is_a_clear_error() -> None:
    r = _cli("run", "pick-and-place", "--robot", str(ARM6_XML), "--ee-site", "no_such_site", "--duration", "1", "--no-progress")
    assert r.returncode == 2
    assert "no_such_site" in r.stderr and "Traceback" not in r.stderr


def test_cli_runs_on_the_named_ee_site(tmp_path: Path) -> None:
    """--ee-site reaches the run, not only the up-front check (it used to be dropped
    there, and a site not named "ee" failed inside the scenario)."""
    xml = tmp_path / "arm6_tool.xml"
    xml.write_text(ARM6_XML.read_text().replace('site name="ee"', 'site name="tool"'))
    out = tmp_path / "run"
    r = _cli(
        "run", "pick-and-place", "--robot", str(xml), "--ee-site", "tool", "--duration", "0.5",
        "--no-progress", "--no-figure", "--out", str(out),
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert (out / "metrics.json").exists()


def test_cli_demo_writes_the_comparison(tmp_path: Path) -> None:
    """The README's main job, shortened: both variants, the side-by-side figure and table."""
    out = tmp_path / "demo"
    r = _cli("demo", "--out", str(out), "--duration", "6", "--no-progress")
    assert r.returncode == 0, r.stderr
    table = (out / "comparison.md").read_text()
    assert "| metric | with fixtures | without fixtures |" in table
    assert "the same, the gripper's wrench counted (J)" in table
    assert (out / "comparison.png").stat().st_size > 10_000
    for sub in ("fixtures", "no-fixtures"):
        m = json.loads((out / sub / "metrics.json").read_text())
        assert m["energy_balance_with_unmodelled_J"] is not None
        assert (out / sub / "log.npz").exists()


def test_cli_operator_parameter_out_of_range() -> None:
    r = _cli("run", "pick-and-place", "--hand-stiffness", "-5", "--duration", "1", "--no-progress")
    assert r.returncode == 2
    assert "hand_stiffness" in r.stderr and "Traceback" not in r.stderr


def test_cli_modification_keeps_its_practised_person_with_other_operator_options() -> None:
    from dataclasses import replace

    from progauto.cli import _practised_operator, build_parser
    from progauto.operator import OperatorParams

    def op(*extra: str) -> OperatorParams:
        return _practised_operator(build_parser().parse_args(["run", "modification", *extra]))

    assert op() == replace(OperatorParams(), timing_std=0.0)
    assert op("--hand-stiffness", "300") == replace(OperatorParams(), timing_std=0.0, hand_stiffness_N_per_m=300.0)
    assert op("--least-jerk-via-times").least_jerk_via_times and op("--least-jerk-via-times").timing_std == 0.0
    assert op("--timing-std", "0.05").timing_std == 0.05


def test_segment_duration_sets_the_persons_pace() -> None:
    """run_pick_and_place(segment_duration_s=...) (``--segment-duration``): the same
    person (seed) cues the end of the first segment later by about the added second
    (scaled by their per-repetition timing factor, exp(0.05 N))."""
    cue = {}
    for sd in (4.5, 5.5):
        _, res = scenarios.run_pick_and_place(seed=0, duration_s=9.0, segment_duration_s=sd)
        first = next((t for t, name, _, _ in res.operator_events if name == "cue"), None)
        assert first is not None, (sd, res.operator_events)
        cue[sd] = first
    assert 0.8 < cue[5.5] - cue[4.5] < 1.25, cue


def test_cli_help_names_the_scenarios_default_pace() -> None:
    """The CLI states the default pace in its help without importing the scenarios (that
    would load MuJoCo at parse time), so the figure is written twice: this keeps the two
    equal."""
    from progauto.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    run = next(a for a in sub.choices["run"]._actions if isinstance(a, argparse._SubParsersAction))
    for parser in (sub.choices["demo"], sub.choices["sweep"], run.choices["pick-and-place"]):
        flag = next(a for a in parser._actions if "--segment-duration" in a.option_strings)
        assert flag.default is None  # resolved by the scenario
        assert f"(default {scenarios.PICK_AND_PLACE_SEGMENT_S:g}," in (flag.help or ""), flag.help


def test_cli_version_names_the_package_and_its_simulators() -> None:
    import importlib.metadata as md

    r = _cli("--version")
    assert r.returncode == 0, r.stderr
    out = r.stdout.strip()
    assert out.startswith(f"progauto {pa.__version__} ("), out
    for dist in ("mujoco", "pin", "numpy"):
        assert f"{dist} {md.version(dist)}" in out, out


def test_cli_segment_duration_out_of_range() -> None:
    for bad in ("-1", "0", "601", "fast"):
        r = _cli("run", "pick-and-place", "--segment-duration", bad, "--duration", "1", "--no-progress")
        assert r.returncode == 2, (bad, r.stderr)
        assert "--segment-duration" in r.stderr and "Traceback" not in r.stderr, (bad, r.stderr)


def test_unreachable_task_is_rejected_before_the_run() -> None:
    from progauto.operator import Segment, Task

    far = np.array([3.0, 0.0, 0.3])
    near = np.array([0.5, 0.0, 0.3])
    q = scenarios.TOOL_DOWN
    task = Task([Segment(via=[(far, q), (near, q)], duration_s=2.0), Segment(via=[(near, q), (far, q)], duration_s=2.0)])
    with pytest.raises(RobotModelError, match="not reachable"):
        simulate(task, SimConfig(duration_s=1.0))


def test_practised_operator_reaches_autonomy_with_fixtures() -> None:
    """Regime: an operator who repeats their timing (timing variation 0), otherwise
    nominal. Measured over seeds 0-9 in the sweep (README, Results); asserted here on one
    fixed seed with the bound the sweep supports."""
    from dataclasses import replace

    from progauto.operator import OperatorParams

    op = replace(OperatorParams(), timing_std=0.0)
    m, _ = scenarios.run_pick_and_place(fixtures=True, seed=1, duration_s=75.0, operator=op)
    assert m["demonstrations_to_autonomy"] is not None and m["demonstrations_to_autonomy"] <= 7, m["demonstrations_to_autonomy"]
    assert m["autonomous_segment_ends"] >= 1
    # After autonomy the DMP's goal test ends each segment; the robot itself is close.
    assert m["dmp_goal_error_at_segment_end_m"] < 1e-4
    assert m["final_position_error_m"] < 0.01
    assert m["energy_balance_max_J"] <= 0.01
    assert m["peak_feedforward_N"] < 20.0
    assert m["peak_feedforward_Nm"] < 2.0


def test_nominal_operator_reaches_autonomy_with_fixtures_in_4_demonstrations() -> None:
    """Regime: the nominal operator (5 % timing variation), fixtures on, the paper's pace
    (5.5 s segments). Measured over 10 seeds in the sweep (README, Results); asserted on
    one fixed seed, the issue's 3-4 demonstrations (this seed: 3). With the time-offset
    rate at 0 (`sync_offset_rate = 0`) it does not reach autonomy in 60 s, and this test
    fails; with the person's force not counted as a lead (`sync_force_compliance = 0`) it
    takes 4 (it took 6 at the earlier 4.5 s pace)."""
    m, _ = scenarios.run_pick_and_place(fixtures=True, seed=2, duration_s=60.0)
    assert m["demonstrations_to_autonomy"] is not None and m["demonstrations_to_autonomy"] <= 4, m["demonstrations_to_autonomy"]
    assert m["energy_balance_max_J"] <= 0.01
    assert m["peak_feedforward_N"] < 20.0
    assert m["peak_feedforward_Nm"] < 2.0


def test_with_a_noisy_wrist_sensor_the_nominal_operator_still_hands_over_in_4() -> None:
    """The force lead of the synchronisation reads the wrist sensor, so sensor noise
    enters the phase rate. Nominal operator, fixtures on, 1 N force noise (0.05 N m)
    through a 30 Hz filter, seed 0, the paper's pace: 4 demonstrations, as with the force
    lead off (`sync_force_compliance = 0`): the noise does not cost a demonstration. (At
    the earlier 4.5 s pace seeds 0-4 took 4, 4, 4, 6, 5, and seed 0 took 5 with the
    force lead off.)"""
    from progauto.metrics import run_metrics
    from progauto.operator import OperatorParams
    from progauto.robot import load_robot

    spec = load_robot(None)
    cfg = SimConfig(
        operator=OperatorParams(), seed=0, duration_s=60.0, robot=spec,
        force_noise_std_n=1.0, torque_noise_std_nm=0.05, filter_cutoff_hz=30.0,
    )
    m = run_metrics(simulate(scenarios.pick_and_place_task(spec), cfg))
    assert m["demonstrations_to_autonomy"] is not None and m["demonstrations_to_autonomy"] <= 4, m["demonstrations_to_autonomy"]
    assert m["energy_balance_max_J"] <= 0.01
    assert m["peak_feedforward_N"] < 20.0
    assert m["peak_feedforward_Nm"] < 2.0


def test_without_fixtures_more_demonstrations_and_larger_error() -> None:
    """Fig. 7 against Fig. 5, the nominal operator, seed 6, the paper's pace. Regime,
    stated (README, Results, 10 seeds of each operator): without fixtures the robot never
    takes over in fewer demonstrations than with them and the RMS tracking error is
    larger on every seed (1.6-3.6x); more demonstrations on 5 of 10 practised seeds and on
    all 9 nominal seeds that reach autonomy within 90 s (the tenth does not). Seed 6: 5
    (58.5 s) against 4 (37.4 s)."""
    with_f, _ = scenarios.run_pick_and_place(fixtures=True, seed=6, duration_s=60.0)
    without, _ = scenarios.run_pick_and_place(fixtures=False, seed=6, duration_s=60.0)
    assert with_f["demonstrations_to_autonomy"] is not None
    assert without["demonstrations_to_autonomy"] is not None
    assert without["demonstrations_to_autonomy"] > with_f["demonstrations_to_autonomy"]
    assert without["rms_tracking_error_m"] > 1.4 * with_f["rms_tracking_error_m"]
    for m in (with_f, without):
        assert m["energy_balance_max_J"] <= 0.01
        assert m["peak_feedforward_N"] < 20.0
        assert m["peak_feedforward_Nm"] < 2.0


@pytest.fixture(scope="module")
def modification_runs() -> list[dict]:
    # Seed 2 over 250 s: the run whose torque peak, at 224.5 s, broke 2 N m before the
    # wrench budget bounded the clock's own acceleration (2.003 N m, commit 237a666).
    return [scenarios.run_modification(seed=s, duration_s=d)[0] for s, d in ((2, 250.0), (3, 150.0))]


def test_modification_is_penetrated_reentered_relearned(modification_runs: list[dict]) -> None:
    """Fig. 6, seeds 2 (250 s) and 3 (150 s): after autonomy a 10 N push (at 77 s on both, in the cycle
    from which the person modifies the segment, the paper's t ~ 74 s); kappa below 0.5
    within 0.5 s of the push's start, the fixture penetrated and re-entered before the
    segment's end, the segment re-fitted from the modified execution. Measured over seeds
    0-4 (150 s): all five re-enter. Re-entry needs the DMP to catch up: with the previous
    phase-acceleration bound (max_phase_accel = 0.5/s) it happened on 1 of 5 seeds at the
    earlier 4.5 s pace."""
    for m in modification_runs:
        assert m["push_start_s"] is not None
        assert m["kappa_below_half_after_s"] is not None and m["kappa_below_half_after_s"] <= 0.5
        assert m["fixture_penetrated"]
        assert m["fixture_reentered"]
        assert m["relearned"]  # the 5 mm bound: the next test


def test_modification_relearned_within_5_mm(modification_runs: list[dict]) -> None:
    """The issue's 5 mm between the re-fitted DMP and the modified execution. Met on all
    five seeds 0-4 at 150 s (1.6-3.5 mm; `python benches/param_study.py modification '{}'
    --seeds 5`; the same over 250 s: the re-fit follows the first modified pass),
    asserted on two (seed 2 over 250 s, seed 3 over 150 s). What limits it is the DMP's resolution: the modified
    segment lasts about 6.6 s and its detour starts within 0.2 s; with the earlier 30
    kernels (`'{"n_kernels": 30}'`, same command, this session's finger servo) the re-fit
    smoothed the push's onset and two of five were over (4.2-5.5 mm; 4.1-5.4 mm before
    this session), which is why the default is 40 (dmp.rs)."""
    for m in modification_runs:
        assert m["relearned_path_max_deviation_m"] <= 0.005


def test_modification_keeps_the_feedforward_bounds(modification_runs: list[dict]) -> None:
    """Peak feedforward within 20 N and 2 N m around a modification, seed 2 over 250 s and
    seed 3 over 150 s (seeds 0-4 over 250 s: 8.1-10.7 N and 1.59-1.89 N m). Measured, and
    this fails without the wrench budget on the reference (`ref_wrench_force =
    ref_wrench_torque = 0`): seed 2 reaches 2.28 N m within 150 s (`python
    benches/param_study.py modification '{"ref_wrench_force": 0, "ref_wrench_torque": 0}'
    --seeds 5`); before the budget bounded the clock's own acceleration where the
    phase-acceleration bound is relaxed (`sync::wrench_phase_accel_bound`), seed 2 reached
    2.003 N m at 224.5 s; before the segment's clock started within the caps (an
    intermediate build of 2026-12-21), seed 2's 21 N and 2.49 N m came from the
    demonstration's initial acceleration at a segment start, outside every look-ahead cap."""
    for m in modification_runs:
        assert m["peak_feedforward_N"] < 20.0
        assert m["peak_feedforward_Nm"] < 2.0


@pytest.mark.xfail(strict=True, reason="known limit (README): after a modification the robot spends tens of seconds off "
                   "the reference at kappa = 0 and the energy residual, as DESIGN.md defines it, passes 0.01 J")
def test_modification_keeps_the_energy_bound(modification_runs: list[dict]) -> None:
    """The issue's energy bound holds in every run, also around a modification: not met
    (measured, seeds 0-4, 150 s: 0.011-0.028 J, 250 s: 0.012-0.042 J; 0.014-0.045 J over
    150 s with the earlier finger servo and 30 kernels). On the two runs here it breaks
    too (measured: the test xfails)."""
    for m in modification_runs:
        assert m["energy_balance_max_J"] <= 0.01




@pytest.fixture(scope="module")
def sync_runs() -> list[dict]:
    return [scenarios.run_sync_comparison(seed=s, duration_s=50.0)[0]["variants"] for s in (1, 3)]


def test_sync_comparison_orientation_synchronisation_hands_over_earlier(sync_runs: list[dict]) -> None:
    """Fig. 8 (translation, pure rotation, translation; nominal person, 5 % timing
    variation), seeds 1 and 3, 50 s: with position + orientation synchronisation the
    robot is autonomous after 3 demonstrations, within every bound; position-only is not
    (its DMP cannot see the person leading the turn) and its orientation error is 4-5x
    larger. Measured, and this fails: with the earlier synchronisation along v_d and a
    constant phase-acceleration bound (`sync_form="time_offset", phase_accel_lin=0,
    phase_accel_ang=0, max_speedup=2`) neither seed hands over (the DMP pauses at the
    rest before the turn), and with the earlier operator (`rest_yield=0`) neither variant
    does on either seed (README, Results; `python benches/param_study.py sync-comparison
    '{}' --seeds 4 --operator '{"rest_yield": 0}'` over seeds 0-3 at 70 s)."""
    for v in sync_runs:
        po, p = v["position+orientation"], v["position-only"]
        assert po["demonstrations_to_autonomy"] is not None and po["demonstrations_to_autonomy"] <= 4
        assert p["demonstrations_to_autonomy"] is None
        assert po["rms_orientation_error_rad"] < 0.5 * p["rms_orientation_error_rad"]
        assert po["energy_balance_max_J"] <= 0.01
        assert po["peak_feedforward_N"] < 20.0 and po["peak_feedforward_Nm"] < 2.0


def _position_only_run(*, seed: int, duration_s: float, dt: float | None = None, **params: object) -> dict:
    """The metrics of Fig. 8's position-only variant alone (the nominal person), with
    Params overrides and, given ``dt``, the plant's timestep (and with it the
    controller's period) set to it."""
    from progauto.metrics import run_metrics
    from progauto.operator import OperatorParams
    from progauto.robot import load_robot

    spec = load_robot()
    if dt is not None:
        spec.model.opt.timestep = dt
    prm = scenarios.position_only(pa.Params(**params))
    cfg = SimConfig(params=prm, operator=OperatorParams(), seed=seed, duration_s=duration_s, robot=spec, gripper_closed_at_start=False)
    return run_metrics(simulate(scenarios.sync_task(spec), cfg))


def test_position_only_synchronisation_keeps_the_feedforward_bounds() -> None:
    """Fig. 8's position-only variant, seed 3, 70 s (nominal person): it never hands over,
    its DMP lags the turn and races to catch up, and each guided repetition it is
    re-fitted to is faster than the last. The speed caps along the learned path (the
    acceleration cap `ref_accel_lin` 1 m/s^2, `ref_accel_ang` 3 rad/s^2 on sigma^2
    |a_nom|, and the wrench budget `ref_wrench_force` 15 N, `ref_wrench_torque` 1.5 N m on
    Lambda_x sigma^2 a_nom) keep the feedforward within the issue's bounds. Measured, and
    this fails without both (`ref_accel_* = ref_wrench_* = 0`): 26.3 N and 5.82 N m;
    either alone holds (the acceleration cap 5.4 N and 1.21 N m, as with both; the
    budget 9.8 N and 1.85 N m). Its energy residual is over the 0.01 J bound either way
    (0.027 J with the caps, 0.032 J without; README, Known limits), so that is not
    asserted here."""
    m = _position_only_run(seed=3, duration_s=70.0)
    assert m["demonstrations_to_autonomy"] is None
    assert m["peak_feedforward_N"] < 20.0
    assert m["peak_feedforward_Nm"] < 2.0


def test_the_energy_residual_off_the_reference_is_first_order_in_the_control_period() -> None:
    """DESIGN.md: over simulated runs the energy balance stays at discretisation level.
    Where it passes 0.01 J (Fig. 8's position-only variant: kappa ~ 0, the robot
    centimetres off the reference for tens of seconds) the test is that it is
    discretisation: with the gripper's unmodelled wrench counted, halving the period of
    plant and controller together halves it (a residual of order dt^2 per step over T/dt
    steps). A wrench missing from the balance, or energy the law makes at any rate,
    does not shrink with dt and moves the ratio toward 1: leaving the fingers' wrench out
    already gives 0.61, over the bound of 0.56. Measured, seed 0, 25 s:
    0.00303 J at 1 ms, 0.00152 J at 0.5 ms (ratio 0.50); over 70 s and 2, 1, 0.5,
    0.25 ms the residual is 21.4 J/s * dt + 0.0001 J (`python
    benches/energy_convergence.py sync-comparison --variant position-only`)."""
    sums = [_position_only_run(seed=0, duration_s=25.0, dt=dt)["energy_balance_with_unmodelled_J"] for dt in (1e-3, 5e-4)]
    assert sums[0] > 1e-3, sums  # there is a residual to measure
    assert 0.44 < sums[1] / sums[0] < 0.56, sums


def test_the_passivity_observer_pays_the_residual_where_the_sensor_sees_every_wrench() -> None:
    """`Params(passivity_observer=True)`: each cycle's positive residual of DESIGN.md's
    balance, with the wrench the wrist sensor measures, is taken from the tank. On Fig. 8's
    position-only run (no object held: the sensor sees the person's whole wrench) the
    metric is then what the first, free demonstration leaves (there the tank, and the
    observer with it, is untouched: 2e-8 J), what the observer took is what the run
    without it leaves, the person and the robot do not notice (the tank stays above
    delta_t, where its level changes nothing: the same RMS error to every digit), and
    the balance with the gripper's wrench counted, which the sensor does not see, keeps
    that wrench's part. Measured, seed 0, 25 s: 0.00327 J without, 2.3e-8 J with
    (0.00327 J taken), and 0.00067 J with the gripper's wrench counted. Off by default
    (README, Known limits: with an object held the sensor sees neither its weight nor
    its inertia, and their work stays outside what the observer pays)."""
    base = pa.Params()
    off, on = (_position_only_run(seed=0, duration_s=25.0, passivity_observer=obs) for obs in (False, True))
    assert off["observer_debit_J"] == 0.0 and off["energy_balance_max_J"] > 1e-3
    assert on["energy_balance_max_J"] < 1e-6
    assert on["tank_min_J"] > base.delta_t
    assert 0.8 * off["energy_balance_max_J"] < on["observer_debit_J"] < 1.25 * off["energy_balance_max_J"]
    assert abs(on["rms_orientation_error_rad"] - off["rms_orientation_error_rad"]) < 1e-12
    assert on["energy_balance_with_unmodelled_J"] > 1e-4


def test_modification_with_the_least_jerk_person_returns_within_the_energy_bound() -> None:
    """With the person's via times of least jerk (`OperatorParams.least_jerk_via_times`,
    README Known limits), seed 2, the seed that never returns with the default person
    (its object lands on the container's wall in every later pass), returns to autonomy
    after the push and keeps every bound: measured 134.6 s, 0.0014 J, 7.4 N / 0.59 N m,
    re-fit 2.2 mm (`python benches/param_study.py modification '{}' --seeds 5 --duration
    250 --operator '{"least_jerk_via_times": true}'`: seeds 1-4 return at 134.6-149.0 s
    within 0.0014-0.0051 J). Stated regime: on this seed the push no longer penetrates
    the fixture (its largest zeta 0.52), so the penetration test above is not asserted
    here; seed 0 with this person reaches autonomy only at 116 s and is never pushed."""
    from dataclasses import replace

    from progauto.operator import OperatorParams

    op = replace(OperatorParams(), timing_std=0.0, least_jerk_via_times=True)
    m, res = scenarios.run_modification(seed=2, duration_s=140.0, operator=op)
    t = res.log.time[: len(res.log)]
    entered = t[np.flatnonzero(res.log["autonomy_entered"] > 0.5)]
    assert m["push_start_s"] is not None and m["kappa_below_half_after_s"] <= 0.5
    assert len(entered) == 2 and entered[1] > m["push_start_s"], entered
    assert m["relearned_path_max_deviation_m"] <= 0.005
    assert m["energy_balance_max_J"] <= 0.01
    assert m["peak_feedforward_N"] < 20.0 and m["peak_feedforward_Nm"] < 2.0
