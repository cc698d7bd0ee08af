"""Theorem 1 at arbitrary states of the project's LWR4+ (Pinocchio's Lambda_x and C_x),
with the terms the core itself computes (progauto.storage_rate)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import progauto as pa
from progauto.dynamics import Dynamics


@pytest.fixture(scope="module")
def dyn() -> Dynamics:
    return Dynamics()


def _task(dyn: Dynamics, q: np.ndarray, qd: np.ndarray) -> pa.TaskSpace:
    t = dyn.compute(q, qd)
    return pa.task_space(t.M.copy(), t.C.copy(), t.J.copy(), t.Jdot.copy(), qd)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


configs = st.tuples(
    st.lists(st.floats(-0.8, 0.8), min_size=7, max_size=7),
    st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7),
)


@settings(deadline=None, max_examples=40)
@given(configs)
def test_lambda_dot_minus_2cx_is_skew_symmetric(dyn: Dynamics, qq: tuple[list[float], list[float]]) -> None:
    """The property the proof uses (Sec. 2.4, with the dot): shown numerically for the
    core's C_x = J_bar^T C J_bar - Lambda J_dot J_bar on the redundant arm, with
    Lambda-dot by central differences along q-dot."""
    lo, hi = dyn.spec.position_lower_rad, dyn.spec.position_upper_rad
    q = lo + (np.array(qq[0]) + 1.0) / 2.0 * (hi - lo)
    qd = np.array(qq[1])
    ts = _task(dyn, q, qd)
    if ts.singular or ts.min_eigenvalue < 1e-2:
        return  # near a singularity Lambda is damped; the identity is for the exact inverse
    h = 1e-6
    lp = _task(dyn, q + h * qd, qd).lambda_x
    lm = _task(dyn, q - h * qd, qd).lambda_x
    lam_dot = (lp - lm) / (2 * h)
    s = lam_dot - 2 * ts.c_x
    scale = max(1.0, np.abs(lam_dot).max(), np.abs(ts.c_x).max())
    assert np.abs(s + s.T).max() <= 1e-5 * scale


def test_skew_check_can_fail(dyn: Dynamics) -> None:
    """With C_x computed without the J-dot term of (29) the symmetric part is far from
    zero: the check above is not vacuous."""
    rng = np.random.default_rng(1)
    q = rng.uniform(-1, 1, 7) * 0.8
    qd = rng.uniform(-1, 1, 7)
    t = dyn.compute(q, qd)
    wrong = pa.task_space(t.M.copy(), t.C.copy(), t.J.copy(), np.zeros_like(t.Jdot), qd)
    h = 1e-6
    lam_dot = (_task(dyn, q + h * qd, qd).lambda_x - _task(dyn, q - h * qd, qd).lambda_x) / (2 * h)
    s = lam_dot - 2 * wrong.c_x
    assert np.abs(s + s.T).max() > 1e-2 * max(1.0, np.abs(lam_dot).max())


states = st.fixed_dictionaries(
    {
        "q": st.lists(st.floats(-0.8, 0.8), min_size=7, max_size=7),
        "qd": st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
        "p_err": st.lists(st.floats(-0.04, 0.04), min_size=3, max_size=3),
        "rot": st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
        "v_err": st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
        "v_pd": st.lists(st.floats(-0.5, 0.5), min_size=6, max_size=6),
        "a_pd": st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6),
        "kappa": st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0)),
        "x_t": st.one_of(st.just(0.0), st.just(10.0), st.floats(0.0, 0.15), st.floats(9.85, 10.0), st.floats(0.0, 10.0)),
        "f_h": st.lists(st.floats(-30.0, 30.0), min_size=6, max_size=6),
        "fixtures": st.booleans(),
    }
)


@settings(deadline=None, max_examples=300)
@given(states)
def test_theorem_1_with_pinocchio_dynamics(dyn: Dynamics, s: dict) -> None:
    lo, hi = dyn.spec.position_lower_rad, dyn.spec.position_upper_rad
    q = lo + (np.array(s["q"]) + 1.0) / 2.0 * (hi - lo)
    ts = _task(dyn, q, np.array(s["qd"]))
    rot = np.array(s["rot"])
    ang = np.linalg.norm(rot)
    q_e = np.array([np.cos(ang), *(np.sin(ang) / ang * rot if ang > 0 else np.zeros(3))])
    x_err = np.concatenate([s["p_err"], q_e[1:]])
    params = pa.Params(fixtures_enabled=s["fixtures"])
    r = pa.storage_rate(
        lambda_x=ts.lambda_x,
        c_x=ts.c_x,
        x_err=x_err,
        q_e=q_e,
        v_err=s["v_err"],
        kappa=s["kappa"],
        x_t=s["x_t"],
        f_h=s["f_h"],
        v_pd=s["v_pd"],
        a_pd=s["a_pd"],
        params=params,
    )
    scale = 1.0 + abs(r["bound"]) + abs(r["dv_dt"])
    assert r["dv_dt"] <= r["bound"] + 1e-9 * scale, r
