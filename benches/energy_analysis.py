"""Where the energy-balance residual of one run comes from.

Usage::

    python benches/energy_analysis.py sync-comparison --seed 0 [--variant position-only]
    python benches/energy_analysis.py pick-and-place --seed 3 [--no-fixtures] [--duration 90]
    python benches/energy_analysis.py modification --seed 2 [--duration 150] [--operator '{"least_jerk_via_times": true}']

Prints ``energy_balance_max_J`` as DESIGN.md defines it (per step
``r_k = V_(k+1) - V_k - v~_k^T F_ext,k dt + (1 - 1/mu_c) v~_k^T D_k v~_k dt``, the sum of
the positive r_k), then the same sum with

* the wrench the controller's dynamics model does not explain counted in ``F_ext``
  (``SimResult.unmodelled_wrench``: on the shipped arm the gripper's fingers);
* the supply ``v~^T F_ext dt`` evaluated with the step's mean relative twist
  ``(v~_k + v~_(k+1)) / 2`` instead of ``v~_k`` (a second-order quadrature of the same
  integral: what changes is discretisation of the balance, not of the controller);
* the positive residuals summed over 100 ms and 1 s blocks (a per-step jitter cancels
  in blocks, a systematic residual does not);
* the metric's sum split between the steps at which the object in the gripper touches
  something (MuJoCo contacts of the held object at step k or k + 1), by what it
  touches (the geom's name, else its body's: the container's walls are its unnamed
  geoms, "container"; its floor "container_floor"), and the rest (``Plant`` in
  ``progauto.sim`` replaced by a subclass that records it; the loop is otherwise
  unchanged; only for scenarios of one simulation, not the sync comparison's two).

Diagnostics only: the metric of ``metrics.json`` stays the one DESIGN.md defines.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    import json
    from dataclasses import replace

    import progauto.sim as sim_mod
    from progauto import scenarios
    from progauto.metrics import energy_residuals
    from progauto.operator import OperatorParams

    # Per simulation (one Plant each), per step: what the held object touches.
    runs: list[list[frozenset[str]]] = []

    class ContactPlant(sim_mod.Plant):  # type: ignore[misc, name-defined]
        """Records, before each step, what the held object is in contact with."""

        def __init__(self, *a: object, **k: object) -> None:
            super().__init__(*a, **k)
            self._touching: list[frozenset[str]] = []
            runs.append(self._touching)

        def _step_trusted(self, tau: np.ndarray, wrench: np.ndarray | None) -> None:
            d, m = self.data, self.model
            held = self.held_object
            hit: set[str] = set()
            if held is not None:
                for i in range(d.ncon):
                    c = d.contact[i]
                    for g, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                        if m.body(m.geom_bodyid[g]).name == held:
                            hit.add(m.geom(other).name or m.body(m.geom_bodyid[other]).name)
            self._touching.append(frozenset(hit))
            super()._step_trusted(tau, wrench)

    sim_mod.Plant = ContactPlant  # type: ignore[misc]

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["pick-and-place", "sync-comparison", "modification"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="s (default 90 or 70 by scenario)")
    ap.add_argument("--variant", default="position+orientation", choices=["position+orientation", "position-only"])
    ap.add_argument("--no-fixtures", action="store_true")
    ap.add_argument("--operator", default="{}", help="modification: OperatorParams overrides as JSON")
    args = ap.parse_args()
    if args.scenario == "modification":
        op = replace(OperatorParams(), **{"timing_std": 0.0, **json.loads(args.operator)})
        _, res = scenarios.run_modification(seed=args.seed, duration_s=args.duration or 150.0, operator=op)
        label = f"modification, seed {args.seed}, operator {args.operator}"
    elif args.scenario == "pick-and-place":
        _, res = scenarios.run_pick_and_place(fixtures=not args.no_fixtures, seed=args.seed, duration_s=args.duration or 90.0)
        label = f"pick-and-place, fixtures={not args.no_fixtures}, seed {args.seed}"
    else:
        _, results = scenarios.run_sync_comparison(seed=args.seed, duration_s=args.duration or 70.0)
        res = results[args.variant]
        label = f"sync-comparison {args.variant}, seed {args.seed}"
    r, keep = energy_residuals(res)
    r_u, _ = energy_residuals(res, unmodelled=True)
    r_mid, _ = energy_residuals(res, unmodelled=True, midpoint_supply=True)
    n = len(r)

    def pos(x: np.ndarray, block: int = 1) -> float:
        x = np.where(keep, x, 0.0)
        if block > 1:
            x = np.add.reduceat(x, np.arange(0, len(x), block))
        return float(np.clip(x, 0.0, None).sum())

    um = res.unmodelled_wrench
    print(label, f"({n} steps)")
    print(f"  energy_balance_max_J (DESIGN.md)                 {pos(r):.4f} J")
    print(f"  + the gripper's wrench counted                   {pos(r_u):.4f} J  (its peak {np.linalg.norm(um[:, :3], axis=1).max():.2f} N, {np.linalg.norm(um[:, 3:], axis=1).max():.3f} N m)")
    print(f"  + supply at the step's mean relative twist       {pos(r_mid):.4f} J")
    print(f"  the last, over 100 ms / 1 s blocks               {pos(r_mid, 100):.4f} / {pos(r_mid, 1000):.4f} J")
    print(f"  net (signed) sum of the last                     {float(r_mid[keep].sum()):.4f} J")
    if len(runs) == 1 and len(runs[0]) >= n + 1:
        # touching[k]: before the plant integrates step k; r_k spans the state after it too.
        touching = runs[0][: n + 1]
        near_sets = [touching[k] | touching[k + 1] for k in range(n)]
        near = np.array([bool(x) for x in near_sets])
        print(
            f"  the first, at steps with the held object in contact {pos(np.where(near, r, 0.0)):.4f} J"
            f" ({int((near & keep).sum())} kept steps), at the others {pos(np.where(near, 0.0, r)):.4f} J"
        )
        for name in sorted(set().union(*near_sets)):
            on = np.array([name in x for x in near_sets])
            print(f"    in contact with {name}: {pos(np.where(on, r, 0.0)):.4f} J ({int((on & keep).sum())} kept steps)")


if __name__ == "__main__":
    main()
