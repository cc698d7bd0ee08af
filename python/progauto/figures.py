"""Figures with the paper's panels (Figs. 5-8), drawn from a run's log."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .sim import rotation_angle  # noqa: E402

if TYPE_CHECKING:
    from .sim import SimResult

__all__ = ["plot_run", "plot_sync_comparison", "plot_comparison"]


def _events(ax: Any, res: "SimResult") -> None:
    """Marks autonomy entry (green) and exit (red) on an axis."""
    log = res.log
    t = log.time[: len(log)]
    for k in np.flatnonzero(log["autonomy_entered"] > 0.5):
        ax.axvline(t[k], color="tab:green", lw=0.8, ls="--")
    for k in np.flatnonzero(log["autonomy_left"] > 0.5):
        ax.axvline(t[k], color="tab:red", lw=0.8, ls="--")


def _yaw_deg(q: np.ndarray) -> np.ndarray:
    """Rotation about the world z axis of the tool (deg), for tool-down orientations."""
    w, x, y, z = q.T
    # Tool x axis in the world: first column of R(q).
    xx = 1 - 2 * (y * y + z * z)
    xy = 2 * (x * y + w * z)
    return np.degrees(np.unwrap(np.arctan2(xy, xx)))


def _energy_balance(ax: Any, res: "SimResult", label: str = "", *, alone: bool = True) -> None:
    """The energy balance over the run: the running sum of the positive residuals
    ``max(r_k, 0)`` (its end is ``energy_balance_max_J``, DESIGN.md) against the issue's
    0.01 J. ``alone``: one run on the axis, which then also gets the bound and, on a
    right axis, the running signed sum of ``r_k`` (the net energy the loop dissipated:
    negative)."""
    from .metrics import energy_residuals

    r, keep = energy_residuals(res)
    if r.size == 0:
        return
    t = res.log.time[1 : len(r) + 1]
    kept = np.where(keep, r, 0.0)
    name = f"{label}: sum of max(r_k, 0)" if label else "sum of max(r_k, 0)"
    ax.plot(t, np.cumsum(np.clip(kept, 0.0, None)), lw=1.2, label=name)
    debit = res.log["observer_debit"]
    if alone and debit.any():
        # What the passivity observer (Params.passivity_observer) paid from the tank.
        ax.plot(res.log.time[: len(debit)], np.cumsum(debit), lw=1.0, ls="--", label="taken from the tank by the observer")
    ax.set_xlabel("t (s)")
    if alone:
        ax.axhline(0.01, color="tab:red", lw=0.8, ls=":", label="0.01 J (issue's bound)")
        ax.set_ylabel("J")
        net = ax.twinx()
        net.plot(t, np.cumsum(kept), lw=0.8, color="tab:gray", label="signed sum of r_k (right)")
        net.set_ylabel("signed sum (J)")
        net.legend(loc="center right", fontsize=8)


def plot_run(res: "SimResult", path: Path | str, *, title: str = "") -> None:
    """Fig. 5/6/7 panels: (a) x and x_d, (b) phase, (c) tau/tau_s, (d) tank, (e) kappa,
    (f) human force/torque, (g) fixture force/torque, (h) demonstrated and learned paths,
    and below them (i) the discrete energy balance (how far from the continuous-time
    passivity of the proof the run is)."""
    log = res.log
    t = log.time[: len(log)]
    mode = log["mode"]
    ref = mode >= 2
    fig = plt.figure(figsize=(12, 13.5), constrained_layout=True)
    grid = fig.add_gridspec(5, 2)
    axs = np.array([[fig.add_subplot(grid[i, j]) for j in range(2)] for i in range(4)])
    ax = axs[0, 0]
    ax.plot(t, res.robot_p[:, 0], label="x (robot)", lw=1.0)
    xd = np.where(ref, log["p_d"][:, 0], np.nan)
    ax.plot(t, xd, label="x_d (DMP)", lw=1.0, ls="--")
    ax.set_ylabel("x (m)")
    ax.set_title("(a) position and reference")
    ax.legend(loc="upper right", fontsize=8)
    ax = axs[0, 1]
    ax.plot(t, np.where(ref, log["phase"], np.nan), lw=1.0)
    ax.set_ylabel("x (phase)")
    ax.set_title("(b) phase of the canonical system")
    ax = axs[1, 0]
    ratio = np.where(ref & (log["tau_s"] > 0), log["tau"] / np.maximum(log["tau_s"], 1e-12), np.nan)
    ax.semilogy(t, ratio, lw=1.0)
    ax.set_ylabel("tau / tau_s")
    ax.set_title("(c) temporal scaling (>1 slower, <1 faster)")
    ax = axs[1, 1]
    ax.plot(t, log["x_t"], lw=1.0)
    ax.set_ylabel("x_t (J)")
    ax.set_title("(d) energy tank")
    ax = axs[2, 0]
    ax.plot(t, log["kappa"], lw=1.2)
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("kappa")
    ax.set_title("(e) progressive automation level")
    _events(ax, res)
    ax = axs[2, 1]
    ax.plot(t, np.linalg.norm(res.person_wrench[:, :3], axis=1), lw=0.8, label="|F_P| (N)")
    ax.plot(t, np.linalg.norm(res.person_wrench[:, 3:], axis=1), lw=0.8, label="|F_R| (Nm)")
    ax.set_title("(f) human force and torque")
    ax.legend(loc="upper right", fontsize=8)
    ax = axs[3, 0]
    fv = log["f_v"]
    ax.plot(t, np.linalg.norm(fv[:, :3], axis=1), lw=0.8, label="|F_v,P| (N)")
    ax.plot(t, np.linalg.norm(fv[:, 3:], axis=1), lw=0.8, label="|F_v,R| (Nm)")
    ax.set_title("(g) virtual fixture force and torque")
    ax.legend(loc="upper right", fontsize=8)
    for a in axs[:3, :].ravel().tolist() + [axs[3, 0]]:
        a.set_xlabel("t (s)")
    ax = axs[3, 1]
    cyc = log["cycle"].astype(int)
    seg = log["segment"].astype(int)
    cmap = plt.get_cmap("viridis")
    ncyc = int(cyc.max()) + 1 if len(cyc) else 1
    for c in range(ncyc):
        sel = (cyc == c) & (seg == 0)
        if sel.any():
            p = res.robot_p[sel]
            ax.plot(p[:, 1], p[:, 2], color=cmap(c / max(ncyc - 1, 1)), lw=0.9, label=f"cycle {c}")
    dmp = res.controller.segment_dmp(0)
    if dmp is not None:
        rp, _ = dmp.rollout(dmp.start_position, dmp.start_orientation, res.dt, dmp.tau_s)
        ax.plot(rp[:, 1], rp[:, 2], "k--", lw=1.5, label="learned (DMP)")
    ax.set_xlabel("y (m)")
    ax.set_ylabel("z (m)")
    ax.set_title("(h) segment A->B: executions and learned path")
    ax.legend(loc="best", fontsize=7, ncol=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax = fig.add_subplot(grid[4, :])
    _energy_balance(ax, res)
    ax.set_title("(i) energy balance (DESIGN.md): positive residuals accumulated over the run")
    ax.legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_sync_comparison(results: Mapping[str, "SimResult"], path: Path | str) -> None:
    """Fig. 8: a translational and a rotational coordinate with their references, the
    errors, kappa and the phase, for each synchronisation variant; below, the energy
    balance of each."""
    fig, axs = plt.subplots(5, len(results), figsize=(6 * len(results), 12.5), constrained_layout=True, squeeze=False)
    for j, (name, res) in enumerate(results.items()):
        log = res.log
        t = log.time[: len(log)]
        ref = log["mode"] >= 2
        ax = axs[0, j]
        ax.plot(t, _yaw_deg(res.robot_q), lw=1.0, label="yaw (robot)")
        ax.plot(t, np.where(ref, _yaw_deg(log["q_d"]), np.nan), lw=1.0, ls="--", label="yaw_d (DMP)")
        ax.set_ylabel("deg")
        ax.set_title(f"{name}: rotation about z")
        ax.legend(fontsize=8)
        ax = axs[1, j]
        pe = np.linalg.norm(log["x_err"][:, :3], axis=1)
        oe = np.degrees(rotation_angle(log["x_err"][:, 3:]))
        ax.plot(t, pe * 1000, lw=0.8, label="|p~| (mm)")
        ax.plot(t, oe, lw=0.8, label="theta_e (deg)")
        ax.set_title("tracking errors")
        ax.legend(fontsize=8)
        ax = axs[2, j]
        ax.plot(t, log["kappa"], lw=1.2)
        ax.set_ylim(-0.05, 1.05)
        ax.set_title("kappa")
        _events(ax, res)
        ax = axs[3, j]
        ax.plot(t, np.where(ref, log["phase"], np.nan), lw=1.0)
        ax.set_title("phase x")
        ax.set_xlabel("t (s)")
        ax = axs[4, j]
        _energy_balance(ax, res)
        ax.set_title("energy balance: positive residuals accumulated")
        ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_comparison(results: Mapping[str, "SimResult"], path: Path | str) -> None:
    """Side by side: kappa, the human force, x and the energy balance over time, with and
    without fixtures (the paper's Fig. 5 against Fig. 7)."""
    fig, axs = plt.subplots(4, 1, figsize=(11, 10), constrained_layout=True, sharex=True)
    for name, res in results.items():
        log = res.log
        t = log.time[: len(log)]
        axs[0].plot(t, log["kappa"], lw=1.2, label=name)
        axs[1].plot(t, np.linalg.norm(res.person_wrench[:, :3], axis=1), lw=0.7, label=name)
        axs[2].plot(t, res.robot_p[:, 0], lw=0.9, label=name)
        _energy_balance(axs[3], res, label=name, alone=False)
    axs[3].axhline(0.01, color="tab:red", lw=0.8, ls=":", label="0.01 J (issue's bound)")
    axs[0].set_ylabel("kappa")
    axs[0].set_ylim(-0.05, 1.05)
    axs[1].set_ylabel("|F_P| (N)")
    axs[2].set_ylabel("x (m)")
    axs[3].set_ylabel("sum of max(r_k, 0) (J)")
    axs[3].set_xlabel("t (s)")
    for a in axs:
        a.legend(fontsize=8, loc="upper right")
    axs[0].set_title("pick-and-place with and without virtual fixtures")
    fig.savefig(path, dpi=90)
    plt.close(fig)
