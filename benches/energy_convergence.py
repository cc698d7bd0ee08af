"""How the energy-balance residual scales with the control period.

Usage::

    python benches/energy_convergence.py sync-comparison --seed 0 [--variant position-only]
    python benches/energy_convergence.py modification --seed 2 [--duration 150]
    python benches/energy_convergence.py pick-and-place --seed 0 [--no-fixtures]
    ... [--dts 0.002,0.001,0.0005,0.00025]

Runs the same scenario with the plant's timestep, and with it the controller's period
(one controller step per plant step, ``progauto.sim``), set to each ``dt``, and prints
``energy_balance_max_J`` as DESIGN.md defines it (the sum of the positive per-step
residuals ``r_k``), the same with the wrench the controller's model does not explain
(the gripper's fingers) counted as external, and the signed sum. Then the least-squares
line ``E(dt) = a dt + b``: the part ``a dt`` vanishes with the period (discretisation of
the balance: per-step residuals of order ``dt^2``, over ``T / dt`` steps), the intercept
``b`` does not (energy the discrete loop would make at any rate, or a wrench missing from
the balance). Writes ``benches/results/energy_convergence_<scenario>.json/.md/.png``.

Everything else is the scenario's default: the person, the task and the controller's
parameters (its periods counted in cycles, e.g. ``damping_update_period``, then last
proportionally less time).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from _common import machine_info, machine_md, md_table, print_machine, text_table, write_results


def _run(args: argparse.Namespace, dt: float) -> dict:
    from progauto import scenarios
    from progauto.metrics import energy_residuals
    from progauto.robot import load_robot

    spec = load_robot(args.robot)
    spec.model.opt.timestep = dt
    t0 = time.perf_counter()
    if args.scenario == "sync-comparison":
        metrics, results = scenarios.run_sync_comparison(seed=args.seed, robot=spec, duration_s=args.duration or 70.0)
        m, res = metrics["variants"][args.variant], results[args.variant]
    elif args.scenario == "modification":
        m, res = scenarios.run_modification(seed=args.seed, robot=spec, duration_s=args.duration or 150.0)
    else:
        metrics, res = scenarios.run_pick_and_place(
            fixtures=not args.no_fixtures, seed=args.seed, robot=spec, duration_s=args.duration or 90.0
        )
        m = metrics
    r, keep = energy_residuals(res)
    return {
        "dt_s": dt,
        "steps": len(r),
        "energy_balance_max_J": float(m["energy_balance_max_J"]),
        "with_unmodelled_J": float(m["energy_balance_with_unmodelled_J"]),
        "signed_sum_J": float(np.where(keep, r, 0.0).sum()),
        "demonstrations_to_autonomy": m.get("demonstrations_to_autonomy"),
        "wall_s": time.perf_counter() - t0,
    }


def _fit(dts: np.ndarray, e: np.ndarray) -> tuple[float, float]:
    """Least squares ``e = a dt + b``."""
    a, b = np.polyfit(dts, e, 1)
    return float(a), float(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", choices=["sync-comparison", "modification", "pick-and-place"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=None, help="s (default: the scenario's)")
    ap.add_argument("--variant", default="position+orientation", choices=["position+orientation", "position-only"])
    ap.add_argument("--no-fixtures", action="store_true")
    ap.add_argument("--robot", default=None, help="MJCF (default: the shipped arm)")
    ap.add_argument("--dts", default="0.002,0.001,0.0005,0.00025", help="control periods, s, comma-separated")
    args = ap.parse_args()
    dts = [float(v) for v in args.dts.split(",")]
    if len(dts) < 2 or any(not (0.0 < d <= 0.005) for d in dts):
        ap.error("--dts: at least two periods in (0, 0.005] s")
    info = machine_info(["mujoco", "pin"])
    print_machine(info)
    label = {
        "sync-comparison": f"sync-comparison {args.variant}",
        "modification": "modification",
        "pick-and-place": f"pick-and-place, fixtures={not args.no_fixtures}",
    }[args.scenario] + f", seed {args.seed}"
    print(label)
    rows = []
    for dt in dts:
        row = _run(args, dt)
        rows.append(row)
        print(
            f"  dt = {dt * 1e3:g} ms: {row['energy_balance_max_J']:.5f} J"
            f" ({row['with_unmodelled_J']:.5f} J with the unmodelled wrench), signed {row['signed_sum_J']:.4f} J"
            f" ({row['wall_s']:.0f} s)",
            flush=True,
        )
    d = np.array(dts)
    a, b = _fit(d, np.array([r["energy_balance_max_J"] for r in rows]))
    a_u, b_u = _fit(d, np.array([r["with_unmodelled_J"] for r in rows]))
    fitted = a * d + b
    worst = float(np.max(np.abs(fitted - [r["energy_balance_max_J"] for r in rows])))
    headers = ["dt (ms)", "energy_balance_max_J", "unmodelled counted (J)", "signed sum (J)", "a dt + b (J)"]
    table = [
        [r["dt_s"] * 1e3, r["energy_balance_max_J"], r["with_unmodelled_J"], r["signed_sum_J"], f]
        for r, f in zip(rows, fitted)
    ]
    fit_text = (
        f"E(dt) = {a:.3g} J/s * dt + {b:.4f} J (largest deviation from the line {worst:.1e} J);"
        f" with the unmodelled wrench counted {a_u:.3g} J/s * dt + {b_u:.4f} J."
        f" At 1 ms the part that vanishes with dt is {a * 1e-3:.4f} J."
    )
    print(text_table(headers, table))
    print(fit_text)
    md = f"### Energy residual against the control period: {label}\n\n{md_table(headers, table)}\n\n{fit_text}\n\n{machine_md(info)}"
    data = {"label": label, "machine": info, "runs": rows, "fit": {"a_J_per_s": a, "b_J": b, "a_unmodelled": a_u, "b_unmodelled": b_u}}
    name = f"energy_convergence_{args.scenario}"
    jpath, mpath = write_results(name, data, md)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    ms = d * 1e3
    ax.plot(ms, [r["energy_balance_max_J"] for r in rows], "o", color="tab:blue", label="energy_balance_max_J (DESIGN.md)")
    ax.plot(ms, [r["with_unmodelled_J"] for r in rows], "s", mfc="none", color="tab:orange", label="the gripper's wrench counted")
    grid = np.linspace(0.0, ms.max(), 50)
    ax.plot(grid, a * grid * 1e-3 + b, "-", lw=0.8, color="tab:blue", label=f"{a:.3g} J/s * dt + {b:.4f} J")
    ax.plot(grid, a_u * grid * 1e-3 + b_u, "--", lw=0.8, color="tab:orange", label=f"{a_u:.3g} J/s * dt + {b_u:.4f} J")
    ax.axhline(0.01, color="tab:red", ls=":", lw=0.8, label="0.01 J (issue's bound)")
    ax.set_xlim(0.0, ms.max() * 1.05)
    ax.set_ylim(0.0, None)
    ax.set_xlabel("control period dt (ms)")
    ax.set_ylabel("sum of max(r_k, 0) (J)")
    ax.set_title(label, fontsize=9)
    ax.legend(fontsize=7)
    ppath = jpath.with_suffix(".png")
    fig.savefig(ppath, dpi=100)
    plt.close(fig)
    print(f"wrote {jpath}, {mpath}, {ppath}")


if __name__ == "__main__":
    main()
