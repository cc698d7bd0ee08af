"""The NumPy baseline (benches/numpy_baseline.py) computes the same guided step as the core.

The baseline is only worth timing (benches/bench_baseline.py) if it does the same work, so
it is checked here against ``progauto.Controller`` on guided sessions of a point-mass plant
(benches/_session.py): the core runs in closed loop, every input of every step is kept, and
the baseline replays them.

* Free-running: the baseline integrates its own DMP, phase clock, kappa and tank from the
  segment start; F_tau, kappa, x_t and tau must agree at every step to 1e-9 (relative).
* Single steps: before each step the baseline's states are set to the core's (from the
  core's record of the previous step), so each step is compared from the same state. This
  covers sessions where the free-running comparison is meaningless: when the DMP pauses
  with the person far outside the fixture (a firm push), xi chatters around 0 and the
  phase rate switches every few tens of milliseconds, which amplifies round-off by about
  ten times per switch; two correct implementations then drift apart (to newtons after a
  few hundred milliseconds) although every single step agrees to ~1e-12.

No timing enters these tests.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import progauto

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))

import _session as session  # noqa: E402
from numpy_baseline import NumpyGuidedController  # noqa: E402

RTOL = 1e-9
#: Floor of the wrench scale in the relative comparison, N (F_tau is zero at the start).
F_FLOOR = 1e-3

_M6 = progauto.Params().m6


def _params(**kw: object) -> progauto.Params:
    """The sessions were designed around the fast phase-acceleration bound (4/s): deep
    pauses and the speed-up bound within a few seconds. The agreement itself holds for any
    parameters; the defaults (1/s, the relative-speed term) are exercised by `defaults` below."""
    return progauto.Params(**{"max_phase_accel": 4.0, "sync_form": "paper", "sync_speed_gain": 0.0, "sync_offset_rate": 0.0, **kw})  # type: ignore[arg-type]
_POSITION_ONLY = [float(_M6[0])] * 3 + [0.0] * 3

#: name -> (keyword arguments of record_guided, what the session must exercise)
SESSIONS: dict[str, dict[str, Any]] = {
    # The person 25 % slower than taught: the DMP waits (xi < 0, tau up to ~3 tau_s).
    "slow_person": dict(push_at=None, duration=2.5, offset=(0.0, 0.0, 0.0)),
    # 35 % faster than taught: the phase rate reaches max_speedup (2).
    "fast_person": dict(push_at=None, duration=1.5),
    # The same person with the speed cap binding (ref_accel_* far below the path's own
    # acceleration at max_speedup): the DMP never reaches max_speedup.
    "fast_person_speed_cap": dict(
        params=_params(ref_accel_lin=0.05, ref_accel_ang=0.05), push_at=None, duration=1.5
    ),
    # Stiff (kappa ~0.5-0.7) with an almost empty tank: beta_r < 1, K and D active.
    "stiff_low_tank": dict(
        params=_params(kappa_0=0.6, x_t0=0.03),
        push_at=None,
        duration=2.0,
        offset=(0.0, 0.0, 0.002),
    ),
    # Eq. (7) as printed, D recomputed every 10 cycles.
    "printed_law_period10": dict(
        params=_params(sync_law="printed", damping_update_period=10, kappa_0=0.3),
        push_at=None,
        duration=2.0,
    ),
    # kappa reaches 1 (Autonomous) and falls back below 0.8 (Guided).
    "autonomy": dict(
        params=_params(kappa_0=0.95), push_at=None, duration=2.0, offset=(0.0, 0.0, 0.0)
    ),
    # A 25 N push through the fixture (zeta up to ~19) that pauses the DMP.
    "push": dict(),
    # The shipped defaults: phase acceleration 1/s and the relative-speed term in xi.
    "defaults": dict(params=progauto.Params()),
    # (8) as printed with its deadband, plus the relative-speed and in-band offset terms.
    "paper_form": dict(params=progauto.Params(sync_form="paper")),
    # The time-offset form (the default before the projection): the lead along v_d.
    "time_offset_form": dict(params=progauto.Params(sync_form="time_offset")),
    # The default form without fixtures: the other rate, no force lead.
    "defaults_no_fixtures": dict(params=progauto.Params(fixtures_enabled=False)),
    "push_stiff_low_tank": dict(params=_params(kappa_0=0.5, x_t0=0.02)),
    # Fixtures off, position-only synchronisation, a much slower person (long pause).
    "no_fixture_position_only": dict(
        params=_params(fixtures_enabled=False, sync_weights=_POSITION_ONLY),
        push_at=None,
        duration=2.6,
    ),
}
#: Sessions without a pause far outside the fixture: compared free-running.
FREE_RUNNING = ["slow_person", "fast_person", "fast_person_speed_cap", "stiff_low_tank", "printed_law_period10", "autonomy"]


@pytest.fixture(scope="module")
def skill_json() -> str:
    return session.teach(
        _params(), session.arm_like_lambda(), session.small_c_x(), session.Task()
    )


_CACHE: dict[str, session.Session] = {}


def recorded(name: str, skill_json: str) -> session.Session:
    if name not in _CACHE:
        _CACHE[name] = session.record_guided(skill_json=skill_json, **SESSIONS[name])
    return _CACHE[name]


def f_rel(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(a - ref)) / max(float(np.max(np.abs(ref))), F_FLOOR))


def check_exercised(name: str, s: session.Session) -> None:
    """The session does what its name says (else the comparison proves less)."""
    assert all(m in ("Guided", "Autonomous") for m in s.modes), set(s.modes)
    tau = s.signal("tau").ravel()
    tau_s = s.dmp.tau_s
    if name.startswith("defaults"):
        assert s.params.sync_speed_gain > 0.0 and s.params.max_phase_accel <= 1.0
        assert s.params.sync_form == "projection" and s.params.sync_offset_rate > 0.0
        # The person's force along the reference (the force lead's input) is not zero.
        along = np.einsum("ij,ij->i", s.signal("f_h")[:, :3], s.signal("v_d")[:, :3])
        assert np.abs(along).max() > 0.01
    if name == "defaults_no_fixtures":
        assert not s.params.fixtures_enabled and s.params.sync_offset_rate_free > 0.0
    if name == "time_offset_form":
        assert s.params.sync_form == "time_offset"
    if name == "paper_form":
        assert s.params.sync_form == "paper" and s.params.sync_offset_rate > 0.0
    if name == "slow_person":
        assert tau.max() > 2.0 * tau_s  # a pause
    if name == "fast_person":
        assert tau.min() < 1.001 * tau_s / s.params.max_speedup  # the speed-up bound reached
    if name == "fast_person_speed_cap":
        assert tau.min() > 1.2 * tau_s / s.params.max_speedup  # held below it by the cap
    if name.startswith("stiff_low_tank") or name == "push_stiff_low_tank":
        assert s.signal("beta_r").min() < 0.5
        assert s.signal("kappa").max() > 0.4
    if name == "autonomy":
        assert "Autonomous" in s.modes and s.modes[-1] == "Guided"
    if name.startswith("push"):
        assert s.signal("zeta").max() > 1.0  # outside the fixture


def assert_step_agrees(k: int, r: Any, s: session.Session, tau_ref: float) -> None:
    f = s.signal("f_tau")[k]
    assert f_rel(r.f_tau, f) <= RTOL, (k, r.f_tau, f)
    kappa = s.signal("kappa")[k, 0]
    assert abs(r.kappa - kappa) <= RTOL * max(kappa, F_FLOOR), (k, r.kappa, kappa)
    x_t = s.signal("x_t")[k, 0]
    assert abs(r.x_t - x_t) <= RTOL * x_t, (k, r.x_t, x_t)
    assert abs(r.tau - tau_ref) <= RTOL * tau_ref, (k, r.tau, tau_ref)
    xi = s.signal("xi")[k, 0]
    assert abs(r.xi - xi) <= RTOL * max(abs(xi), 1.0), (k, r.xi, xi)
    assert abs(r.beta_r - s.signal("beta_r")[k, 0]) <= RTOL, k
    assert abs(r.zeta - s.signal("zeta")[k, 0]) <= RTOL * max(s.signal("zeta")[k, 0], 1.0), k


@pytest.mark.parametrize("name", FREE_RUNNING)
def test_free_running_baseline_matches_the_core(name: str, skill_json: str) -> None:
    s = recorded(name, skill_json)
    check_exercised(name, s)
    b = NumpyGuidedController(s.dmp, s.params, *s.m0)
    tau = s.signal("tau").ravel()
    for k in range(len(s.p)):
        r = b.step(session.DT, s.p[k], s.q[k], s.v[k], s.f_h[k], s.lam, s.c_x)
        assert_step_agrees(k, r, s, tau[k])


@pytest.mark.parametrize("name", list(SESSIONS))
def test_each_step_matches_the_core_from_the_same_state(name: str, skill_json: str) -> None:
    s = recorded(name, skill_json)
    check_exercised(name, s)
    p_d, q_d, v_d = s.signal("p_d"), s.signal("q_d"), s.signal("v_d")
    phase = s.signal("phase").ravel()
    tau = s.signal("tau").ravel()
    kappa = s.signal("kappa").ravel()
    x_t = s.signal("x_t").ravel()
    b = NumpyGuidedController(s.dmp, s.params, *s.m0)
    n = len(s.p)
    for k in range(n):
        # The core's state before step k: its reference (p_d, Q_d, v_d = [z; w_s] / tau) of
        # step k, and phase, tau, kappa and x_t after step k - 1.
        tau_before = tau[k - 1] if k else s.dmp.tau_s
        b.set_state(
            p_d=p_d[k],
            q_d=q_d[k],
            z=v_d[k, :3] * tau_before,
            w_s=v_d[k, 3:] * tau_before,
            x=phase[k - 1] if k else 1.0,
            tau=tau_before,
            kappa=kappa[k - 1] if k else s.params.kappa_0,
            x_t=x_t[k - 1] if k else s.params.x_t0,
        )
        r = b.step(session.DT, s.p[k], s.q[k], s.v[k], s.f_h[k], s.lam, s.c_x)
        assert_step_agrees(k, r, s, tau[k])
        # The DMP advance: the baseline's new state is the core's reference of step k + 1.
        assert abs(b.x - phase[k]) <= 1e-15, k
        if k + 1 < n:
            assert np.max(np.abs(b.p_d - p_d[k + 1])) <= 1e-12, k
            assert np.max(np.abs(b.q_d - q_d[k + 1])) <= 1e-12, k


def test_free_running_agrees_up_to_the_push(skill_json: str) -> None:
    """In the push session the free-running baseline agrees until the push pauses the DMP
    far outside the fixture (where the chattering phase rate amplifies round-off)."""
    s = recorded("push", skill_json)
    b = NumpyGuidedController(s.dmp, s.params, *s.m0)
    tau = s.signal("tau").ravel()
    push_start = int(round(1.2 / session.DT))
    for k in range(push_start):
        r = b.step(session.DT, s.p[k], s.q[k], s.v[k], s.f_h[k], s.lam, s.c_x)
        assert_step_agrees(k, r, s, tau[k])


def test_kernels_and_forcing_match_the_core(skill_json: str) -> None:
    s = recorded("slow_person", skill_json)
    b = NumpyGuidedController(s.dmp, s.params, *s.m0)
    stored = json.loads(s.dmp.to_json())
    np.testing.assert_allclose(b.centers, stored["centers"], rtol=1e-15, atol=0)
    np.testing.assert_allclose(b.widths, stored["widths"], rtol=1e-13, atol=0)
    assert b.weights.shape == (s.params.n_kernels, 6)
    # Across the demonstrated phase, the gate (u in [1, 1.05]) and beyond.
    for x in np.concatenate(
        (np.linspace(1.0, 0.3, 200), np.exp(-np.linspace(1.0, 1.1, 50)), [1e-10, 1e-300])
    ):
        ref = np.asarray(s.dmp.forcing(float(x)))
        got = b.forcing(float(x))
        assert np.max(np.abs(got - ref)) <= 1e-12 * max(float(np.max(np.abs(ref))), 1e-9), (
            x,
            got,
            ref,
        )
