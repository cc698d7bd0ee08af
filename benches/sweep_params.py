"""`progauto sweep` with Params overrides (the sweep itself takes the defaults).

Usage::

    python benches/sweep_params.py '{"passivity_observer": true}' [--seeds 10 --duration 90 --out DIR]

Wraps `scenarios.run_pick_and_place` with the given Params before the sweep's worker
processes fork, so every run of `progauto.sweep.run_sweep` uses them; prints the sweep's
tables and writes `results.json` / `results.md` into `--out` (default
`runs/sweep-params`). The README's figures of the sweep with the passivity observer on
come from this (as an equivalent one-off script, 19 min on a 2-core VM).
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path


def main() -> None:
    import progauto as pa
    from progauto import scenarios, sweep

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("params", help="Params overrides as JSON")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--duration", type=float, default=90.0)
    ap.add_argument("--out", type=Path, default=Path("runs/sweep-params"))
    args = ap.parse_args()
    prm = pa.Params(**json.loads(args.params))
    # The workers are forked from this process (Linux): they see the wrapped function.
    scenarios.run_pick_and_place = functools.partial(scenarios.run_pick_and_place, params=prm)
    sweep.run_sweep(out=args.out, seeds=args.seeds, duration_s=args.duration, progress=True)


if __name__ == "__main__":
    main()
