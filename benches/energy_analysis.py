"""Where the energy-balance residual of one run comes from.

Usage::

    python benches/energy_analysis.py sync-comparison --seed 0 [--variant position-only]
    python benches/energy_analysis.py pick-and-place --seed 3 [--no-fixtures] [--duration 90]

Prints ``energy_balance_max_J`` as DESIGN.md defines it (per step
``r_k = V_(k+1) - V_k - v~_k^T F_ext,k dt + (1 - 1/mu_c) v~_k^T D_k v~_k dt``, the sum of
the positive r_k), then the same sum with

* the wrench the controller's dynamics model does not explain counted in ``F_ext``
  (``SimResult.unmodelled_wrench``: on the shipped arm the gripper's fingers);
* the supply ``v~^T F_ext dt`` evaluated with the step's mean relative twist
  ``(v~_k + v~_(k+1)) / 2`` instead of ``v~_k`` (a second-order quadrature of the same
  integral: what changes is discretisation of the balance, not of the controller);
* the positive residuals summed over 100 ms and 1 s blocks (a per-step jitter cancels
  in blocks, a systematic residual does not).

Diagnostics only: the metric of ``metrics.json`` stays the one DESIGN.md defines.
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    from progauto import scenarios
    from progauto.metrics import energy_residuals

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["pick-and-place", "sync-comparison"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="s (default 90 or 70 by scenario)")
    ap.add_argument("--variant", default="position+orientation", choices=["position+orientation", "position-only"])
    ap.add_argument("--no-fixtures", action="store_true")
    args = ap.parse_args()
    if args.scenario == "pick-and-place":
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


if __name__ == "__main__":
    main()
