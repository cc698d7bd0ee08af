"""Metrics of a simulated run (DESIGN.md, "Scenarios and metrics").

* ``demonstrations_to_autonomy``: task cycles from the first (free) one up to and
  including the cycle in which autonomy is entered (the paper's "three demonstrations").
* ``human_effort_Ns``: the integral of ``|F_P|`` (the person's force) over the run;
  ``human_effort_Nms`` the same for ``|F_R|``.
* Energy balance, per step k::

      r_k = (V_(k+1) - V_k) - v~_k^T F_ext,k dt + (1 - 1/mu_c) v~_k^T D_k v~_k dt

  with V of (38) as the controller reports it (``storage``), ``F_ext`` every wrench the
  controller does not command (the person's and a held object's weight). The proof says
  ``r_k <= 0`` in continuous time; ``energy_balance_max_J`` is the sum of ``max(r_k, 0)``
  over the run, excluding the steps at which V jumps because a segment starts (the DMP
  reset moves x~ and v~) or the mode changes; those jumps are reported separately
  (``energy_reset_jumps_J``). What remains is discretisation (the controller holds F_tau
  for a millisecond while the plant integrates) and what the controller's dynamics
  model leaves out: ``energy_balance_with_unmodelled_J`` is the same sum with the wrench
  that model does not explain counted as external too (``SimResult.unmodelled_wrench``;
  on the shipped arm the gripper's fingers, locked in Pinocchio's model and a position
  servo in MuJoCo), ``peak_unmodelled_N``/``_Nm`` its size.
* ``observer_debit_J``: the energy the passivity observer took from the tank over the run
  (``Params.passivity_observer``; 0 when it is off). It bills each cycle's positive
  residual of the same balance, computed with the wrench the wrist sensor measures, to
  the tank: where the sensor sees every external wrench, ``energy_balance_max_J`` is then
  0 by construction, and ``energy_balance_with_unmodelled_J`` shows what the sensor
  does not see.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ._core import MODES
from .sim import rotation_angle

if TYPE_CHECKING:
    from .sim import SimResult

__all__ = ["run_metrics", "modification_metrics", "energy_residuals"]

_GUIDED = MODES.index("Guided")
_AUTO = MODES.index("Autonomous")
_DWELL = MODES.index("Dwell")
_FREE = MODES.index("Free")


def energy_residuals(
    res: "SimResult", *, unmodelled: bool = False, midpoint_supply: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Per-step residuals r_k of the discrete energy balance, and a mask of the steps that
    are kept (no segment start or mode change between k - 1 and k + 1).

    ``unmodelled=True`` counts the wrench the controller's dynamics model does not
    explain (``SimResult.unmodelled_wrench``: on the shipped arm the gripper's fingers) as
    external as well. ``midpoint_supply=True`` evaluates the supply with the step's mean
    relative twist ``(v~_k + v~_(k+1)) / 2`` instead of ``v~_k`` (a second-order
    quadrature of the same integral; diagnostics, ``benches/energy_analysis.py``: the
    metric is DESIGN.md's left-point form)."""
    log = res.log
    mu_c = res.controller.params.mu_c
    dt = res.step_dt[: len(res.log) - 1] if len(res.step_dt) else res.dt
    V = log["storage"]
    v_err = log["v_err"]
    diss = log["dissipation"]
    f_ext = res.external_wrench[: len(V)]
    if unmodelled and len(res.unmodelled_wrench):
        f_ext = f_ext + res.unmodelled_wrench[: len(V)]
    n = len(V) - 1
    if n <= 0:
        return np.zeros(0), np.zeros(0, dtype=bool)
    v_sup = 0.5 * (v_err[:-1] + v_err[1:]) if midpoint_supply else v_err[:-1]
    r = (V[1:] - V[:-1]) - np.einsum("ij,ij->i", v_sup, f_ext[:-1]) * dt + (1 - 1 / mu_c) * diss[:-1] * dt
    mode = log["mode"]
    seg = log["segment"]
    cyc = log["cycle"]
    same = (mode[1:] == mode[:-1]) & (seg[1:] == seg[:-1]) & (cyc[1:] == cyc[:-1])
    # A record's storage V is computed before the supervisor's transition at the end of
    # its step, its labels after: the reset of a segment that starts at the end of step
    # k shows in the labels between k - 1 and k but in V between k and k + 1. So both
    # steps around a label change are left out.
    keep = same.copy()
    keep[1:] &= same[:-1]
    # Idle steps carry no storage of (38).
    keep &= mode[:-1] != MODES.index("Idle")
    # Cycles lost by a (simulated) link fault carry a stale record: not a step of (37).
    if len(res.step_dt):
        ran = np.ones(len(V), dtype=bool)
        same = np.all(log.rows[1 : len(V)] == log.rows[: len(V) - 1], axis=1)
        ran[1:] = ~same
        keep &= ran[:-1] & ran[1:]
    return r, keep


def run_metrics(res: "SimResult") -> dict[str, Any]:
    """The metrics of one run, as in ``metrics.json``."""
    log = res.log
    # Each step's own length (it differs from res.dt under the dt-jitter fault).
    dt = res.step_dt if len(res.step_dt) == len(res.person_wrench) else res.dt
    t = log.time[: len(log)]
    mode = log["mode"]
    x_err = log["x_err"]
    ref = (mode == _GUIDED) | (mode == _AUTO) | (mode == _DWELL)
    pe = np.linalg.norm(x_err[:, :3], axis=1)
    oe = rotation_angle(x_err[:, 3:])
    entered = np.flatnonzero(log["autonomy_entered"] > 0.5)
    cyc = log["cycle"]
    m: dict[str, Any] = {}
    if entered.size:
        k = int(entered[0])
        m["demonstrations_to_autonomy"] = int(cyc[k]) + 1
        m["time_to_autonomy_s"] = float(t[k])
    else:
        m["demonstrations_to_autonomy"] = None
        m["time_to_autonomy_s"] = None
    m["rms_tracking_error_m"] = float(np.sqrt(np.mean(pe[ref] ** 2))) if ref.any() else 0.0
    m["max_tracking_error_m"] = float(pe[ref].max()) if ref.any() else 0.0
    m["rms_orientation_error_rad"] = float(np.sqrt(np.mean(oe[ref] ** 2))) if ref.any() else 0.0
    fp = np.linalg.norm(res.person_wrench[:, :3], axis=1)
    fr = np.linalg.norm(res.person_wrench[:, 3:], axis=1)
    m["human_effort_Ns"] = float(np.sum(fp * dt))
    m["human_effort_Nms"] = float(np.sum(fr * dt))
    if entered.size:
        k = int(entered[0])
        m["human_effort_to_autonomy_Ns"] = float(np.sum((fp * dt)[:k]))
    else:
        m["human_effort_to_autonomy_Ns"] = None
    x_t = log["x_t"]
    m["tank_min_J"] = float(x_t.min())
    m["tank_max_J"] = float(x_t.max())
    kap = log["kappa"]
    m["kappa_min"] = float(kap.min())
    m["kappa_max"] = float(kap.max())
    # Autonomous segment ends: the DMP's goal test passed (that is what ends them); the
    # robot's own error beside it.
    robot_pos_err = []
    robot_rot_err = []
    dmp_pos_err = []
    for k, g, qg in res.segment_goals:
        robot_pos_err.append(float(np.linalg.norm(res.robot_p[k] - g)))
        dot = abs(float(np.dot(res.robot_q[k], qg)))
        robot_rot_err.append(float(2 * np.arccos(min(1.0, dot))))
        dmp_pos_err.append(float(np.linalg.norm(log["p_d"][k] - g)))
    m["autonomous_segment_ends"] = len(robot_pos_err)
    m["final_position_error_m"] = max(robot_pos_err) if robot_pos_err else None
    m["final_orientation_error_rad"] = max(robot_rot_err) if robot_rot_err else None
    m["dmp_goal_error_at_segment_end_m"] = max(dmp_pos_err) if dmp_pos_err else None
    r, keep = energy_residuals(res)
    m["energy_balance_max_J"] = float(np.clip(r[keep], 0.0, None).sum()) if r.size else 0.0
    m["energy_balance_worst_step_J"] = float(r[keep].max()) if keep.any() else 0.0
    m["energy_reset_jumps_J"] = float(np.abs(r[~keep]).sum()) if r.size else 0.0
    m["observer_debit_J"] = float(log["observer_debit"].sum())
    # The same balance with the wrench the controller's model does not explain (the
    # gripper's fingers on the shipped arm) counted as external, and how large it was.
    # None when the run did not record it (SimConfig(unmodelled_wrench=False)).
    um = res.unmodelled_wrench
    if res.unmodelled_tracked and len(um):
        r_u, keep_u = energy_residuals(res, unmodelled=True)
        m["energy_balance_with_unmodelled_J"] = float(np.clip(r_u[keep_u], 0.0, None).sum()) if r_u.size else 0.0
        m["peak_unmodelled_N"] = float(np.linalg.norm(um[:, :3], axis=1).max())
        m["peak_unmodelled_Nm"] = float(np.linalg.norm(um[:, 3:], axis=1).max())
    else:
        m["energy_balance_with_unmodelled_J"] = None
        m["peak_unmodelled_N"] = None
        m["peak_unmodelled_Nm"] = None
    ff = log["feedforward"]
    m["peak_feedforward_N"] = float(np.linalg.norm(ff[:, :3], axis=1).max())
    m["peak_feedforward_Nm"] = float(np.linalg.norm(ff[:, 3:], axis=1).max())
    m["cycles_completed"] = int(cyc[-1]) if len(cyc) else 0
    m["simulated_s"] = float(np.sum(dt)) if np.ndim(dt) else float(len(log) * dt)
    m["wall_time_s"] = float(res.wall_time_s)
    m["dynamics_path"] = "native" if res.dynamics_native else "python"
    m["loop_path"] = "native" if res.native_loop else "python"
    m["fits"] = len(res.fits)
    m["cue_errors"] = len(res.cue_errors)
    m["singular_steps"] = int((log["singular"] > 0.5).sum())
    return m


def modification_metrics(res: "SimResult", *, segment: int) -> dict[str, Any]:
    """Fig. 6: kappa's fall after the push, fixture penetration and re-entry, and how
    close the re-learned DMP is to the modified execution."""
    log = res.log
    t = log.time[: len(log)]
    grabs = [e for e in res.operator_events if e[1] == "grab"]
    m: dict[str, Any] = {"push_start_s": None}
    if not grabs:
        return m
    t0 = grabs[0][0]
    m["push_start_s"] = float(t0)
    k0 = int(np.searchsorted(t, t0))
    kap = log["kappa"]
    below = np.flatnonzero(kap[k0:] < 0.5)
    m["kappa_below_half_after_s"] = float(below[0] * res.dt) if below.size else None
    zeta = log["zeta"]
    seg = log["segment"]
    cyc = log["cycle"]
    # The modified execution: from the segment's start in that cycle to its end.
    c_mod = int(cyc[k0])
    in_seg = np.flatnonzero((seg == segment) & (cyc == c_mod))
    if in_seg.size == 0:
        return m
    ks, ke = int(in_seg[0]), int(in_seg[-1])
    z = zeta[ks : ke + 1]
    out_idx = np.flatnonzero(z > 1.0)
    m["fixture_penetrated"] = bool(out_idx.size)
    m["fixture_reentered"] = bool(out_idx.size and (z[out_idx[-1] :] < 1.0).any())
    # The re-fit the controller ran at the segment's end, from its recording of this
    # execution: roll that DMP out from the executed start and compare with the
    # executed path (the robot's measured poses).
    fitted_after = [
        dmp for (tf, sf), dmp in zip(res.fits, res.fit_dmps) if sf == segment and tf >= t[ke] - 1e-9
    ]
    m["relearned"] = bool(fitted_after)
    if fitted_after:
        dmp = fitted_after[0]
        p_exec = res.robot_p[ks : ke + 1]
        q_exec = res.robot_q[ks : ke + 1]
        rp, _ = dmp.rollout(p_exec[0], q_exec[0], res.dt, dmp.tau_s)
        n = min(len(rp), len(p_exec))
        dev = np.linalg.norm(rp[:n] - p_exec[:n], axis=1)
        m["relearned_path_max_deviation_m"] = float(dev.max())
        m["relearned_path_rms_deviation_m"] = float(np.sqrt(np.mean(dev**2)))
    return m
