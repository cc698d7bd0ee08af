"""Shared helpers of the Python benchmarks: machine description, per-call timing
statistics, and writing results under ``benches/results/`` (JSON + a markdown fragment).

Nothing here asserts on a time: the benchmarks report, they never fail on a figure.
"""

from __future__ import annotations

import gc
import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
RESULTS_DIR = BENCH_DIR / "results"


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (``"unknown"`` elsewhere)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def version_of(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def machine_info(extra_packages: Sequence[str] = ()) -> dict[str, Any]:
    """What the figures were measured on, and with what."""
    import progauto

    packages = {"numpy": np.__version__, "progauto": progauto.__version__}
    for name in extra_packages:
        packages[name] = version_of(name)
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "python_implementation": platform.python_implementation(),
        "packages": packages,
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "load_average_at_start": load_average(),
    }


def load_average() -> list[float] | None:
    """1, 5 and 15 minute load averages (other work on this machine skews the figures)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def print_machine(info: dict[str, Any]) -> None:
    print(f"machine : {info['cpu']}, {info['cores']} cores, {info['platform']}")
    print(f"python  : {info['python']} ({info['python_implementation']})")
    pk = ", ".join(
        f"{k} {v if v is not None else '(not installed)'}" for k, v in info["packages"].items()
    )
    print(f"packages: {pk}")
    print(f"command : {info['command']}")
    print(f"load    : {info['load_average_at_start']} (1/5/15 min) at start")
    print()


def timer_overhead_ns(n: int = 200_000) -> float:
    """Median cost of one back-to-back ``perf_counter_ns()`` pair, ns."""
    pc = time.perf_counter_ns
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        t0 = pc()
        t1 = pc()
        out[i] = t1 - t0
    return float(np.median(out))


def stats_us(samples_ns: np.ndarray, overhead_ns: float) -> dict[str, float]:
    """Median, p99, p99.9, max and mean in microseconds after subtracting the timer
    overhead (the median of an empty timed interval)."""
    s = (np.asarray(samples_ns, dtype=np.float64) - overhead_ns) / 1e3
    return {
        "n": int(s.size),
        "median_us": float(np.median(s)),
        "p99_us": float(np.percentile(s, 99.0)),
        "p999_us": float(np.percentile(s, 99.9)),
        "max_us": float(np.max(s)),
        "mean_us": float(np.mean(s)),
    }


class GcPaused:
    """Context manager: the cyclic garbage collector off while timing (reference counting
    still frees every temporary at once, as in a real loop)."""

    def __enter__(self) -> GcPaused:
        self.was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.was_enabled:
            gc.enable()


def time_each(fn: Callable[[], object], n: int) -> np.ndarray:
    """Times ``n`` individual calls of the zero-argument ``fn``, ns each."""
    pc = time.perf_counter_ns
    out = np.empty(n, dtype=np.int64)
    for i in range(n):
        t0 = pc()
        fn()
        t1 = pc()
        out[i] = t1 - t0
    return out


def md_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    def cell(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1 or abs(v) >= 1e5 else f"{v:.2f}"
        return str(v)

    lines = ["| " + " | ".join(headers) + " |", "| " + " | ".join("---" for _ in headers) + " |"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def text_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    def cell(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1 or abs(v) >= 1e5 else f"{v:.2f}"
        return str(v)

    cells = [[cell(v) for v in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) for i, h in enumerate(headers)]
    out = [
        "  ".join(
            h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in enumerate(zip(headers, widths))
        )
    ]
    out.append("  ".join("-" * w for w in widths))
    for r in cells:
        out.append(
            "  ".join(
                c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))
            )
        )
    return "\n".join(out)


def machine_md(info: dict[str, Any]) -> str:
    pk = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    return (
        f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}; {pk}.\n"
        f"Command: `{info['command']}`; load average at start {info['load_average_at_start']}.\n"
    )


def write_results(name: str, data: dict[str, Any], markdown: str) -> tuple[Path, Path]:
    """Writes ``benches/results/<name>.json`` and ``<name>.md``."""
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    jpath = RESULTS_DIR / f"{name}.json"
    mpath = RESULTS_DIR / f"{name}.md"
    jpath.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    mpath.write_text(markdown.rstrip() + "\n", encoding="utf-8")
    return jpath, mpath


def alternate(runs: int, variants: Sequence[tuple[str, Callable[[], Any]]]) -> dict[str, list[float]]:
    """``runs`` rounds of every variant in turn (a, b, a, b, ...), so that a drift of the
    machine's speed hits all alike. Each variant returns a ``progauto.sim.SimResult``; the
    result is microseconds per 1 ms step (the loop's wall time over its steps) per run, by
    label."""
    us: dict[str, list[float]] = {label: [] for label, _ in variants}
    for _ in range(runs):
        for label, run in variants:
            r = run()
            us[label].append(r.wall_time_s / len(r.log) * 1e6)
    return us


def ab_result(us: dict[str, list[float]], runs: int, duration_s: float) -> dict[str, Any]:
    """Prints the machine, then each label's per-run figures (``summarise_alternating``),
    and returns the JSON record of an alternating A/B benchmark."""
    import time

    info = machine_info()
    print_machine(info)
    out: dict[str, Any] = {
        "machine": info,
        "runs": runs,
        "duration_s": duration_s,
        "load_average": load_average(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    }
    summarise_alternating(us, "closed loop,", out)
    return out


def summarise_alternating(us: dict[str, list[float]], what: str, out: dict[str, Any]) -> None:
    """Prints each label's per-run figures, median and range (``what`` names the series) and
    stores them in ``out[label]``."""
    for label, v in us.items():
        a = np.asarray(v)
        print(
            f"{what} {label:6s}: us per step {np.round(a, 1).tolist()}; median {np.median(a):.1f}, "
            f"range {a.min():.1f}-{a.max():.1f} ({a.max() / a.min():.2f}x); real-time factor median "
            f"{1000.0 / np.median(a):.1f}x"
        )
        out[label] = {"us_per_step": v, "median": float(np.median(a)), "min": float(a.min()), "max": float(a.max())}
