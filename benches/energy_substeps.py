"""How much of the energy-balance residual is the simulation's own sampling: the plant
integrated in substeps within the controller's 1 ms period, with the simulated person's
hand held over the period (as shipped) or continuous within it.

Usage::

    python benches/energy_substeps.py sync-comparison --seed 0 [--variant position-only]
    python benches/energy_substeps.py modification --seed 2 [--duration 150]
    ... [--substeps 1,2,4]

Why: the simulated person's hand is an impedance (``progauto.operator``) evaluated once a
millisecond and applied to the plant as a constant wrench over the step. A sampled spring
of stiffness K held over a period T does work the continuous one does not (Colgate and
Schenkel's sampled virtual wall: about ``K T / 2 |v|^2`` a second), and DESIGN.md's
balance, whose supply is the left-point ``v~_k^T F_k dt``, counts it as a residual. A
real hand is not sampled. The controller, which is sampled, is left as it is: its
period stays 1 ms and it sees the wrist sensor once a period.

For each count of substeps N the plant (MuJoCo) runs N steps of ``dt / N`` per
controller period, the controller's torque held, and

* ``hand held``: the person's wrench of the period held too (N = 1 is the shipped loop);
* ``hand continuous``: the person's wrench of the period plus the change of the hand's
  impedance since the sample, ``-K dp - D dv`` and ``-K_r dtheta - D_r domega`` (the
  hand's target and yield state held for the period, as they are in the person's own
  model between two of its steps).

Prints ``energy_balance_max_J`` as DESIGN.md defines it, the same with the gripper's
wrench counted as external, and the demonstrations to autonomy. Diagnostics only: the
shipped loop is N = 1 with the hand held; the Python loop runs (a ``Plant`` subclass),
so a run takes a few times longer than through the native loop.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from typing import Any

import numpy as np


def _run(args: argparse.Namespace, n_sub: int, continuous: bool) -> dict[str, Any]:
    import mujoco

    import progauto.sim as sim_mod
    from progauto import scenarios
    from progauto.metrics import energy_residuals, run_metrics
    from progauto.operator import OperatorParams

    # The modification's person is the practised one (as `progauto run modification`).
    base = {"timing_std": 0.0} if args.scenario == "modification" else {}
    op = replace(OperatorParams(), **{**base, **json.loads(args.operator)})
    k, d = op.hand_stiffness_N_per_m, op.hand_damping_Ns_per_m
    kr, dr = op.hand_rot_stiffness_Nm_per_rad, op.hand_rot_damping_Nms_per_rad

    def rotvec(r: np.ndarray) -> np.ndarray:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, r.reshape(9))
        if q[0] < 0:
            q = -q
        v = np.zeros(3)
        mujoco.mju_quat2Vel(v, q, 1.0)
        return v

    class SubstepPlant(sim_mod.Plant):  # type: ignore[misc, name-defined]
        """The plant in ``n_sub`` substeps a period, the hand held or continuous."""

        def _step_trusted(self, tau: np.ndarray, wrench: np.ndarray | None) -> None:
            # Each substep is the shipped plant step (its ctrl, mj_applyFT, mj_step2,
            # mj_step1) at dt / n_sub; only the wrench differs when the hand is continuous.
            if n_sub == 1:
                super()._step_trusted(tau, wrench)
                return
            m, dd = self.model, self.data
            dt = m.opt.timestep
            vel = np.zeros(6)  # [omega; v] at the tool point, world axes
            mujoco.mj_objectVelocity(m, dd, mujoco.mjtObj.mjOBJ_SITE, self._sid, vel, 0)
            p0, r0, vel0 = self._ee_xpos.copy(), self._ee_xmat.reshape(3, 3).copy(), vel.copy()
            m.opt.timestep = dt / n_sub
            try:
                for j in range(n_sub):
                    w = wrench
                    if wrench is not None and continuous and j > 0:
                        mujoco.mj_objectVelocity(m, dd, mujoco.mjtObj.mjOBJ_SITE, self._sid, vel, 0)
                        w = wrench.copy()
                        w[:3] += -k * (self._ee_xpos - p0) - d * (vel[3:] - vel0[3:])
                        w[3:] += -kr * rotvec(self._ee_xmat.reshape(3, 3) @ r0.T) - dr * (vel[:3] - vel0[:3])
                    super()._step_trusted(tau, w)
            finally:
                m.opt.timestep = dt

    real = sim_mod.Plant
    sim_mod.Plant = SubstepPlant  # type: ignore[misc]
    try:
        if args.scenario == "modification":
            _, res = scenarios.run_modification(seed=args.seed, duration_s=args.duration or 150.0, operator=op)
        else:
            _, results = scenarios.run_sync_comparison(seed=args.seed, duration_s=args.duration or 70.0, operator=op)
            res = results[args.variant]
    finally:
        sim_mod.Plant = real  # type: ignore[misc]
    r, keep = energy_residuals(res)
    r_u, _ = energy_residuals(res, unmodelled=True)

    def pos(x: np.ndarray) -> float:
        return float(np.clip(np.where(keep, x, 0.0), 0.0, None).sum())

    return {
        "substeps": n_sub,
        "hand": "continuous" if continuous else "held",
        "energy_balance_max_J": pos(r),
        "energy_balance_with_unmodelled_J": pos(r_u),
        "demonstrations_to_autonomy": run_metrics(res)["demonstrations_to_autonomy"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["sync-comparison", "modification"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="s (default 70 or 150 by scenario)")
    ap.add_argument("--variant", default="position-only", choices=["position+orientation", "position-only"])
    ap.add_argument("--operator", default="{}", help="OperatorParams overrides as JSON")
    ap.add_argument("--substeps", default="1,2,4")
    args = ap.parse_args()
    label = args.scenario + (f" {args.variant}" if args.scenario == "sync-comparison" else "")
    print(f"{label}, seed {args.seed}: energy_balance_max_J (DESIGN.md) / the gripper's wrench counted, J")
    for n in (int(s) for s in args.substeps.split(",")):
        for continuous in ((False,) if n == 1 else (False, True)):
            row = _run(args, n, continuous)
            print(
                f"  {n} substep{'s' if n > 1 else ' '} a period, hand {row['hand']:<10}  "
                f"{row['energy_balance_max_J']:.4f} / {row['energy_balance_with_unmodelled_J']:.4f}"
                f"   demonstrations to autonomy: {row['demonstrations_to_autonomy']}"
            )


if __name__ == "__main__":
    main()
