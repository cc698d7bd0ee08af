"""The sweep's tables: every point over its own seeds only, runs that never reached
autonomy counted, not hidden in a median."""

from __future__ import annotations

from progauto import scenarios, sweep


def _row(fixtures: bool, seed: int, demos: int | None, *, timing: float = 0.05, k_rot: float = 3.0) -> dict:
    return {
        "fixtures": fixtures,
        "seed": seed,
        "hand_stiffness": 200.0,
        "yield_time": 0.2,
        "timing_std": timing,
        "hand_rot_stiffness": k_rot,
        **{k: None for k in sweep._KEYS},
        "demonstrations_to_autonomy": demos,
    }


def test_summarise_counts_the_runs_that_never_reached_it() -> None:
    rows = [_row(True, 0, 4), _row(True, 1, None), _row(True, 2, 6)]
    s = sweep.summarise(rows, "demonstrations_to_autonomy")
    assert s == {"n": 3, "reached": 2, "median": 5.0, "min": 4.0, "max": 6.0}
    assert sweep._fmt(s, 1.0, 0) == "5 [4, 6] (2/3)"
    assert sweep._fmt(sweep.summarise([_row(True, 0, None)], "demonstrations_to_autonomy")) == "none of 1"


def test_each_table_takes_only_its_own_points() -> None:
    rows = [_row(True, s, 6) for s in range(3)]  # nominal operator, nominal grip
    rows += [_row(True, s, 4, timing=0.0) for s in range(3)]  # practised
    rows += [_row(False, s, None, timing=0.0) for s in range(3)]
    # A firmer grip: must appear in its own table only.
    rows += [_row(True, s, 9, timing=0.0, k_rot=10.0) for s in range(2)]
    rows += [_row(False, s, 7, timing=0.0, k_rot=10.0) for s in range(2)]
    md = sweep._tables(rows, 3)
    practised = md.split("Operator who repeats their timing")[1].split("\n\n")[1]
    assert "| demonstrations to autonomy | 4 [4, 4] | none of 3 |" in practised
    grip = md.split("grip's rotational stiffness")[1]
    assert "| 3 | 4 [4, 4] | none of 3 |" in grip
    assert "| 10 | 9 [9, 9] | 7 [7, 7] |" in grip
    assert "| 30 | not run | not run |" in grip


def test_the_pace_reaches_every_run_and_the_tables_say_it() -> None:
    """``progauto sweep --segment-duration S``: every job carries the pace (None: the
    scenario's default), and the tables name it."""
    default = sweep._jobs(2, 10.0)
    paced = sweep._jobs(2, 10.0, 5.5)
    assert len(paced) == len(default) > 0
    assert {j[-1] for j in default} == {None} and {j[-1] for j in paced} == {5.5}
    # The same runs otherwise.
    assert [j[:-1] for j in paced] == [j[:-1] for j in default]
    rows = [_row(True, s, 4) for s in range(2)]
    assert "The person's pace: segments of 5.5 s" in sweep._tables(rows, 2, 5.5)
    assert f"The person's pace: the scenario's default ({scenarios.PICK_AND_PLACE_SEGMENT_S:g} s segments)" in sweep._tables(rows, 2)
