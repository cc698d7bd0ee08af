"""Runs every benchmark and rewrites BENCHMARKS.md.

Usage (from anywhere; paths are relative to the repository)::

    python benches/run_all.py                  # everything (~3 min on 2 vCPUs)
    python benches/run_all.py --quick          # a smoke test with tiny settings (~40 s)
    python benches/run_all.py --only core,worst_case
    python benches/run_all.py --report-only    # rewrite BENCHMARKS.md from the last results

Benchmarks (``--only`` names):

* ``core``: ``cargo bench -p progauto-core --bench step`` (criterion): ``Controller::step``
  in each mode, the DMP step and parts, the damping, the task space, DMP fit over
  length and kernel count. Read back from ``target/criterion/*/*/new/{estimates,sample}.json``.
* ``worst_case``: ``cargo bench -p progauto-core --bench worst_case``: 10^6 consecutive
  ``Controller::step`` calls of a taught task (``target/bench-worst-case.json``).
* ``python``: ``benches/bench_python_step.py`` (the step from Python with numpy inputs).
* ``baseline``: ``benches/bench_baseline.py`` (plain NumPy implementation of the step).
* ``peers``: ``benches/bench_peers.py`` (movement_primitives, pydmps; skipped with a note
  when they are not importable: ``pip install .[bench]``).
* ``closed_loop``: ``benches/bench_closed_loop.py`` (real-time factor of the MuJoCo +
  Pinocchio loop, its per-step profile, memory, and the worst case from Python).

Each benchmark writes ``benches/results/<name>.json`` (this script stores the criterion
and worst-case figures there too, as ``core.json`` and ``worst_case.json``, with the
command, the versions and the load), and BENCHMARKS.md is generated from whatever results
exist, so ``--only`` refreshes some sections and keeps the others (each section states
when and how it was measured). Goals are reported next to each figure, met or not; this
script never fails on a figure.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import importlib.util
import json
import math
import os
import platform
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

BENCH_DIR = Path(__file__).resolve().parent
ROOT = BENCH_DIR.parent
RESULTS = BENCH_DIR / "results"
sys.path.insert(0, str(BENCH_DIR))

ALL = ("core", "worst_case", "python", "baseline", "peers", "closed_loop")

GOAL_CORE_MEDIAN_US = 1.0
GOAL_CORE_P999_US = 5.0
GOAL_PY_MEDIAN_US = 3.0
GOAL_DMP_STEP_X = 20.0
GOAL_DMP_FIT_X = 100.0
GOAL_RTF = 20.0
AIM_RTF = 50.0

# ---------------------------------------------------------------- machine and versions


def sh(cmd: list[str], cwd: Path = ROOT) -> str:
    try:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, check=False).stdout.rstrip()
    except OSError:
        return ""


def cpu_times() -> tuple[float, float, float]:
    """(busy, steal, children) CPU seconds: the whole machine's busy time from /proc/stat
    (user, nice, system, irq, softirq), the hypervisor's steal time, and this process's
    waited-for children (the benchmarks)."""
    import resource

    hz = os.sysconf("SC_CLK_TCK")
    busy = steal = 0.0
    try:
        with open("/proc/stat", encoding="utf-8") as f:
            v = [int(x) for x in f.readline().split()[1:]]
        busy = (v[0] + v[1] + v[2] + v[5] + v[6]) / hz
        steal = (v[7] if len(v) > 7 else 0) / hz
    except (OSError, ValueError, IndexError):
        pass
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return busy, steal, r.ru_utime + r.ru_stime


def loadavg() -> list[float]:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return []


def machine() -> dict[str, Any]:
    from _common import cpu_model

    mem_gib = None
    mhz = None
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    mem_gib = int(line.split()[1]) / 2**20
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("cpu MHz"):
                    mhz = float(line.split(":")[1])
                    break
    except OSError:
        pass
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "cpu_mhz": mhz,
        "mem_gib": mem_gib,
        "kernel": platform.release(),
        "platform": platform.platform(),
    }


def cargo_lock_version(name: str) -> str | None:
    try:
        lines = (ROOT / "Cargo.lock").read_text(encoding="utf-8").splitlines()
    except OSError:
        return None
    for i, line in enumerate(lines):
        if line.strip() == f'name = "{name}"' and i + 1 < len(lines):
            return lines[i + 1].split('"')[1]
    return None


def versions() -> dict[str, Any]:
    from _common import version_of

    dirty = [
        ln[3:]
        for ln in sh(["git", "status", "--porcelain", "--", "crates", "python"]).splitlines()
        if ln.strip()
    ]
    return {
        "git_commit": sh(["git", "rev-parse", "--short", "HEAD"]),
        "git_dirty_source_files": dirty,
        "rustc": sh(["rustc", "-V"]),
        "criterion": cargo_lock_version("criterion"),
        "nalgebra": cargo_lock_version("nalgebra"),
        "python": platform.python_version(),
        "numpy": version_of("numpy"),
        "progauto": version_of("progauto"),
    }


def target_dir() -> Path:
    if os.environ.get("CARGO_TARGET_DIR"):
        return Path(os.environ["CARGO_TARGET_DIR"])
    out = sh(["cargo", "metadata", "--format-version", "1", "--no-deps"])
    try:
        return Path(json.loads(out)["target_directory"])
    except (ValueError, KeyError):
        return ROOT / "target"


def run_logged(cmd: list[str], log_name: str, env: dict[str, str] | None = None) -> tuple[int, float, str]:
    """Runs ``cmd`` from the repository root, streaming its output to the terminal and to
    ``benches/results/<log_name>.log``. Returns (return code, wall s, output)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    print(f"\n$ {shlex.join(cmd)}", flush=True)
    c0 = cpu_times()
    t0 = time.perf_counter()
    out_lines: list[str] = []
    with subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **(env or {})},
    ) as p:
        assert p.stdout is not None
        for line in p.stdout:
            sys.stdout.write(line)
            out_lines.append(line)
        rc = p.wait()
    wall = time.perf_counter() - t0
    c1 = cpu_times()
    LAST_CPU.clear()
    LAST_CPU.update(
        {
            "benchmark_cores": (c1[2] - c0[2]) / wall,
            "other_cores": max(0.0, (c1[0] - c0[0]) - (c1[2] - c0[2])) / wall,
            "steal_cores": (c1[1] - c0[1]) / wall,
        }
    )
    text = "".join(out_lines)
    (RESULTS / f"{log_name}.log").write_text(text, encoding="utf-8")
    print(
        f"[{log_name}: exit {rc}, {wall:.0f} s wall; CPU used by other processes meanwhile: "
        f"{LAST_CPU['other_cores']:.2f} cores, steal {LAST_CPU['steal_cores']:.2f}]",
        flush=True,
    )
    return rc, wall, text


#: CPU use during the last run_logged command (cores, averaged over its wall time).
LAST_CPU: dict[str, float] = {}


def save(name: str, data: dict[str, Any]) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def load(name: str) -> dict[str, Any] | None:
    try:
        return json.loads((RESULTS / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def now() -> str:
    return _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")


# ---------------------------------------------------------------- runners


def run_core(quick: bool) -> None:
    tdir = target_dir()
    rc, _, _ = run_logged(
        ["cargo", "bench", "-p", "progauto-core", "--bench", "step", "--no-run"], "core_build"
    )
    if rc != 0:
        save("core", {"error": "cargo bench --no-run failed (see benches/results/core_build.log)", "date": now()})
        return
    cmd = ["cargo", "bench", "-p", "progauto-core", "--bench", "step"]
    if quick:
        cmd += ["--", "--quick"]
    start = time.time()
    load0 = loadavg()
    rc, wall, _ = run_logged(cmd, "core")
    load1 = loadavg()
    benches: dict[str, Any] = {}
    crit = tdir / "criterion"
    for est in sorted(crit.glob("*/*/new/estimates.json")):
        if est.stat().st_mtime < start - 1:
            continue  # stale: not measured in this run
        d = est.parent
        try:
            e = json.loads(est.read_text())
            s = json.loads((d / "sample.json").read_text())
            b = json.loads((d / "benchmark.json").read_text())
        except (OSError, ValueError):
            continue
        per_iter = sorted(t / i for t, i in zip(s["times"], s["iters"]))
        benches[b["full_id"]] = {
            "median_ns": e["median"]["point_estimate"],
            "mean_ns": e["mean"]["point_estimate"],
            "mad_ns": e["median_abs_dev"]["point_estimate"],
            "p99_ns": percentile(per_iter, 99.0),
            "max_ns": per_iter[-1],
            "min_ns": per_iter[0],
            "samples": len(per_iter),
            "iterations": int(sum(s["iters"])),
        }
    save(
        "core",
        {
            "benchmark": "core",
            "date": now(),
            "command": shlex.join(cmd),
            "exit_code": rc,
            "wall_s": wall,
            "load_before": load0,
            "load_after": load1,
            "cpu": dict(LAST_CPU),
            "machine": machine(),
            "versions": versions(),
            "quick": quick,
            "benches": benches,
        },
    )


def run_worst_case(quick: bool) -> None:
    tdir = target_dir()
    path = RESULTS / "worst_case_raw.json"
    env = {"PROGAUTO_WC_JSON": str(path)}
    if quick:
        env.update({"PROGAUTO_WC_STEPS": "100000", "PROGAUTO_WC_SESSION_S": "10"})
    cmd = ["cargo", "bench", "-p", "progauto-core", "--bench", "worst_case"]
    if path.exists():
        path.unlink()
    load0 = loadavg()
    rc, wall, _ = run_logged(cmd, "worst_case", env)
    load1 = loadavg()
    try:
        raw = json.loads(path.read_text())
    except (OSError, ValueError):
        raw = None
    prefix = " ".join(f"{k}={v}" for k, v in env.items() if k != "PROGAUTO_WC_JSON")
    save(
        "worst_case",
        {
            "benchmark": "worst_case",
            "date": now(),
            "command": (prefix + " " if prefix else "") + shlex.join(cmd),
            "exit_code": rc,
            "wall_s": wall,
            "load_before": load0,
            "load_after": load1,
            "cpu": dict(LAST_CPU),
            "machine": machine(),
            "versions": versions(),
            "quick": quick,
            "target_json": str(tdir / "bench-worst-case.json"),
            "raw": raw,
        },
    )


def run_python_script(name: str, script: str, args: list[str]) -> None:
    cmd = [sys.executable, str(Path("benches") / script), *args]
    load0 = loadavg()
    rc, wall, _ = run_logged(cmd, name)
    meta = {
        "date": now(),
        "command": shlex.join(["python", str(Path("benches") / script), *args]),
        "exit_code": rc,
        "wall_s": wall,
        "load_before": load0,
        "load_after": loadavg(),
        "cpu": dict(LAST_CPU),
    }
    save(f"{name}_run", meta)


def peers_available() -> tuple[bool, str]:
    missing = [
        m
        for m in ("movement_primitives", "pydmps", "scipy", "pytransform3d")
        if importlib.util.find_spec(m) is None
    ]
    if missing:
        return False, "not importable: " + ", ".join(missing) + " (install with `pip install .[bench]`)"
    return True, ""


# ---------------------------------------------------------------- formatting


def percentile(sorted_vals: list[float], q: float) -> float:
    """Linear-interpolated percentile of an ascending list."""
    if not sorted_vals:
        return math.nan
    pos = (len(sorted_vals) - 1) * q / 100.0
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_vals) - 1)
    return sorted_vals[lo] + (sorted_vals[hi] - sorted_vals[lo]) * (pos - lo)


def t_ns(ns: float | None) -> str:
    """A duration given in ns, in a readable unit."""
    if ns is None or (isinstance(ns, float) and math.isnan(ns)):
        return "n/a"
    if ns < 1e3:
        return f"{ns:.0f} ns"
    if ns < 1e6:
        return f"{ns / 1e3:.3g} us" if ns < 1e4 else f"{ns / 1e3:.1f} us"
    return f"{ns / 1e6:.3g} ms" if ns < 1e7 else f"{ns / 1e6:.1f} ms"


def us(v: float | None, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "n/a"
    return f"{v:.{digits}g}" if abs(v) < 100 else f"{v:.0f}"


def met(ok: bool | None) -> str:
    return "n/a" if ok is None else ("met" if ok else "**NOT met**")


def table(headers: list[str], rows: list[list[Any]]) -> str:
    out = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def cpu_note(meta: dict[str, Any]) -> str:
    c = meta.get("cpu") or {}
    if "other_cores" not in c:
        return ""
    return (
        f"; meanwhile other processes used {c['other_cores']:.2f} of the {os.cpu_count()} cores on average "
        f"(hypervisor steal {c['steal_cores']:.2f})"
    )


def header_block(meta: dict[str, Any], *, extra_versions: str = "") -> str:
    m = meta.get("machine") or {}
    v = meta.get("versions") or {}
    cpu = f"{m.get('cpu', '?')}, {m.get('cores', '?')} cores"
    if m.get("cpu_mhz"):
        cpu += f", {m['cpu_mhz']:.0f} MHz"
    if m.get("mem_gib"):
        cpu += f", {m['mem_gib']:.0f} GiB RAM"
    if m.get("kernel"):
        cpu += f"; Linux {m['kernel']}"
    lines = [f"- Machine: {cpu}"]
    vs = []
    if v.get("git_commit"):
        dirty = v.get("git_dirty_source_files") or []
        vs.append(
            f"commit `{v['git_commit']}`"
            + (f" + uncommitted changes in {', '.join(f'`{d}`' for d in dirty)}" if dirty else "")
        )
    for k in ("rustc", "criterion", "nalgebra", "python", "numpy", "progauto"):
        if v.get(k):
            vs.append(v[k] if k == "rustc" else f"{k} {v[k]}")
    if extra_versions:
        vs.append(extra_versions)
    if vs:
        lines.append("- Versions: " + "; ".join(vs))
    lines.append(f"- Command: `{meta.get('command', '?')}`" + (f" ({meta['wall_s']:.0f} s wall)" if meta.get("wall_s") else ""))
    lines.append(
        f"- Measured {meta.get('date', '?')}; load average (1/5/15 min) {meta.get('load_before')} before, "
        f"{meta.get('load_after')} after (the benchmark itself counts ~1){cpu_note(meta)}"
        + (" - **quick mode, not representative**" if meta.get("quick") else "")
    )
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- sections

CORE_WHAT = {
    "controller_step/free": "first demonstration (Free, recorded)",
    "controller_step/guided": "learned skill, person guiding, fixtures on, kappa 0 -> 0.045",
    "controller_step/guided_period10": "the same, damping_update_period = 10",
    "controller_step/guided_diag_lambda": "guided with a diagonal Lambda_x",
    "controller_step/autonomous": "autonomous segment up to its end by convergence",
    "controller_step/autonomous_period10": "the same, damping_update_period = 10",
    "dmp/step": "CartesianDmp::step over a rollout (the default N)",
    "dmp/forcing": "forcing term (11 kernels in the window)",
    "dmp/reference": "reference() (brackets + forcing)",
    "dmp/advance_with": "integrator step",
    "dmp/path_table": "path table of the projection form (rollout at fit, outside the step)",
    "dmp/path_lead": "projected lead (pruned search of a 126-entry window; every step of the default form), 3 mm and 0.05 rad off the path",
    "dmp/wrench_cap": "the wrench budget's cap, longest scan (113 entries ahead; every damping_update_period-th step)",
    "damping/damping_arm_lambda": "impedance::damping, coupled Lambda_x (the recomputation)",
    "damping/damping_diag_lambda": "the same, diagonal Lambda_x",
    "taskspace/task_space_7": "task_space::<7> (Lambda_x, C_x, J_bar)",
    "taskspace/joint_torque_7": "joint_torque::<7>",
    "step_parts/check_measurement": "input check of one step",
    "step_parts/check_measurement_cholesky": "its Cholesky of Lambda_x",
    "step_parts/quat_error": "orientation error",
    "step_parts/sync_xi_and_clock": "synchronisation xi + phase clock",
    "step_parts/reference_velocity": "reference velocity",
    "step_parts/fixture": "virtual fixture",
    "step_parts/law": "control law (30)",
    "step_parts/tank_kappa_storage": "tank, kappa, storage",
    "step_parts/converged_test": "segment-end test",
    "damping/cholesky": "Cholesky of Lambda_x",
    "damping/l_try_inverse": "inverse of the factor",
    "damping/a_product": "L^-1 K L^-T",
    "damping/symmetric_eigen": "6x6 SymmetricEigen",
    "damping/reconstruct": "reconstruct D",
}

STEP_ORDER = ["free", "guided", "guided_period10", "guided_diag_lambda", "autonomous", "autonomous_period10"]
GROUP_ORDER = ["dmp", "damping", "step_parts", "taskspace"]


def core_section(core: dict[str, Any] | None, py_default_period: int | None) -> tuple[str, list[list[str]]]:
    goals: list[list[str]] = []
    md = "## 1. Core (Rust, criterion)\n\n"
    if not core or "benches" not in core:
        return md + f"Not run{': ' + core['error'] if core and 'error' in core else ''}.\n\n", goals
    b = core["benches"]
    md += header_block(core) + "\n"
    md += (
        "Criterion 0.5 (`crates/progauto-core/benches/step.rs`): each sample is the mean over many "
        "iterations; **median** is criterion's median of the per-iteration sample times, **p99** and "
        "**max** are over those samples (10-20 per bench), so they show run-to-run spread, not single-call "
        "tails (those are in section 2). The `controller_step/*` benches replay a closed-loop session on a "
        "rigid body with an arm-like coupled `Lambda_x` (see `benches/core_report.md`).\n\n"
    )
    if py_default_period is not None:
        md += (
            f"Default `damping_update_period` = {py_default_period}: D = sqrt(kappa) G(Lambda_x) + D_0 is exact in "
            f"kappa every cycle, G is recomputed every {py_default_period} cycles"
            + (" (so the `*_period10` rows run the default Params too)" if py_default_period == 10 else "")
            + ".\n\n"
        )
    rows = []
    step_keys = sorted(
        (k for k in b if k.startswith("controller_step/")),
        key=lambda k: (STEP_ORDER.index(k.split("/")[1]) if k.split("/")[1] in STEP_ORDER else 99, k),
    )
    for k in step_keys:
        r = b[k]
        is_goal = k.split("/")[1] in ("free", "guided", "autonomous")
        rows.append(
            [
                f"`{k}`",
                CORE_WHAT.get(k, ""),
                f"**{t_ns(r['median_ns'])}**" if is_goal else t_ns(r["median_ns"]),
                t_ns(r["p99_ns"]),
                t_ns(r["max_ns"]),
                (f"{met(r['median_ns'] <= GOAL_CORE_MEDIAN_US * 1e3)} (<= 1 us)" if is_goal else ""),
            ]
        )
    md += "### Controller::step per mode\n\n"
    md += table(["bench", "what", "median", "p99", "max", "goal median <= 1 us"], rows) + "\n\n"
    for mode in ("free", "guided", "autonomous"):
        k = f"controller_step/{mode}"
        if k in b:
            goals.append(
                [
                    f"Core `Controller::step` median <= 1 us ({mode}, criterion)",
                    t_ns(b[k]["median_ns"]),
                    met(b[k]["median_ns"] <= GOAL_CORE_MEDIAN_US * 1e3),
                ]
            )
    other = sorted(
        (k for k in b if k.split("/")[0] in GROUP_ORDER),
        key=lambda k: (GROUP_ORDER.index(k.split("/")[0]), k),
    )
    if other:
        md += "### DMP step and the step's parts\n\n"
        md += table(
            ["bench", "what", "median", "p99", "max"],
            [[f"`{k}`", CORE_WHAT.get(k, ""), t_ns(b[k]["median_ns"]), t_ns(b[k]["p99_ns"]), t_ns(b[k]["max_ns"])] for k in other],
        )
        md += "\n\n"
    lengths = sorted(
        ((float(k.split("/")[1].rstrip("s")), k) for k in b if k.startswith("dmp_fit_length/")),
    )
    if lengths:
        md += "### DMP fit: growth with the demonstration's length (the default N, 1 kHz)\n\n"
        rows = []
        xs, ys = [], []
        for dur, k in lengths:
            n = int(round(dur * 1000)) + 1
            r = b[k]
            xs.append(n)
            ys.append(r["median_ns"])
            rows.append(
                [f"{dur:g} s", f"{n}", f"**{t_ns(r['median_ns'])}**" if dur in (1, 10, 60) else t_ns(r["median_ns"]),
                 t_ns(r["p99_ns"]), t_ns(r["max_ns"]), f"{r['median_ns'] / n:.0f} ns"]
            )
        md += table(["length", "samples", "median", "p99", "max", "per sample"], rows) + "\n\n"
        k10 = "dmp_fit_length/10s"
        if k10 in b:
            ok = b[k10]["median_ns"] <= 1e6
            md += (
                f"Goal (issue 2): a fit of a 10 s, 1 kHz demonstration at the chosen N in <= 1 ms: "
                f"{t_ns(b[k10]['median_ns'])}, {met(ok)}. Where it goes (callgrind, benches/core_report.md): "
                "the four LWR backfitting passes over 11 kernels per sample (38 % of the instructions), the 11 kernel exps per sample (15 %) and "
                "quaternion logs of the discrete-consistent targets; three passes would save a quarter at "
                "6.8 instead of 3.6 um RMS.\n\n"
            )
            goals.append(["DMP fit of a 10 s demonstration <= 1 ms (issue 2)", t_ns(b[k10]["median_ns"]), met(ok)])
        if len(xs) >= 2:
            mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
            slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
            icpt = my - slope * mx
            md += (
                f"Least-squares line: {slope:.0f} ns per sample + {t_ns(max(icpt, 0.0))} "
                f"(from {lengths[0][0]:g} s to {lengths[-1][0]:g} s the length grows {xs[-1] / xs[0]:.0f}x and "
                f"the time {ys[-1] / ys[0]:.0f}x): linear in the length.\n\n"
            )
    kernels = sorted((int(k.split("/")[1]), k) for k in b if k.startswith("dmp_fit_kernels/"))
    if kernels:
        md += "### DMP fit: growth with the number of kernels N (10 s demonstration)\n\n"
        md += table(
            ["N", "median", "p99", "max"],
            [[str(n), t_ns(b[k]["median_ns"]), t_ns(b[k]["p99_ns"]), t_ns(b[k]["max_ns"])] for n, k in kernels],
        )
        first, last = b[kernels[0][1]]["median_ns"], b[kernels[-1][1]]["median_ns"]
        md += (
            f"\n\nFrom N = {kernels[0][0]} to {kernels[-1][0]} ({kernels[-1][0] / kernels[0][0]:.0f}x the kernels) "
            f"the fit takes {last / first:.2f}x as long: each sample touches the same window of 11 kernels "
            "whatever N is, so N hardly matters.\n\n"
        )
    return md, goals


def worst_case_section(wc: dict[str, Any] | None, default_period: int | None) -> tuple[str, list[list[str]]]:
    goals: list[list[str]] = []
    md = "## 2. Worst case: 10^6 consecutive `Controller::step` calls (Rust)\n\n"
    if not wc or not wc.get("raw"):
        return md + "Not run (or the bench wrote no JSON).\n\n", goals
    raw = wc["raw"]
    md += header_block(wc) + "\n"
    md += (
        f"`crates/progauto-core/benches/worst_case.rs`: the two-segment task of the tests taught on the "
        f"rigid body (coupled `Lambda_x`) by the simulated person: free first cycle, guided cycles with "
        f"the learned DMPs and fixtures until kappa = 1, then autonomous segments with the gripper dwell; "
        f"{raw.get('sessions')} sessions of {raw.get('session_s')} s with `reset()` between. `Instant` around "
        "`step` only; segment ends, autonomy entered and the Dwell -> next segment cycles are included "
        "(the `transition cycles` row). Microseconds.\n\n"
    )

    def rows_of(rep: dict[str, Any]) -> list[list[str]]:
        rows = []
        subsets = [rep["all"], *rep.get("modes", []), *rep.get("subsets", [])]
        for s in subsets:
            name = s["subset"]
            bold = name == "all"
            f = (lambda x: f"**{us(x)}**") if bold else us
            rows.append(
                [name, f"{s['calls']}", us(s["mean_us"]), f(s["p50_us"]), us(s["p99_us"]), f(s["p99_9_us"]),
                 us(s["p99_99_us"]), f(s["max_us"])]
            )
        return rows

    heads = ["subset", "calls", "mean", "p50", "p99", "p99.9", "p99.99", "max"]
    reps = [raw, *raw.get("variants", [])]
    for i, rep in enumerate(reps):
        same = ""
        if i > 0 and default_period == 10 and "period = 10" in rep.get("label", ""):
            same = " - the same settings as the default now (a second, independent run)"
        md += f"**{rep.get('label', '')}** ({rep.get('wall_s', 0):.1f} s wall){same}:\n\n"
        md += table(heads, rows_of(rep)) + "\n\n"
        mix = ", ".join(
            f"{m['mode']} " + (f"{m['share'] * 100:.2f} %" if m["share"] >= 1e-4 else f"{m['calls']} calls")
            for m in rep.get("mode_mix", [])
        )
        if mix:
            md += f"Mode mix (the mode each step ran in): {mix}.\n"
        fits = rep.get("fits") or {}
        if fits.get("count"):
            md += (
                f"Fits between cycles (outside `step`): {fits['count']}, median {us(fits['median_us'])} us, "
                f"max {us(fits['max_us'])} us.\n"
            )
        md += "\n"
    if default_period and default_period > 1:
        md += (
            f"With G recomputed every {default_period} cycles, p99 (~{us(raw['all']['p99_us'])} us) is the recomputing cycle "
            f"(one in {default_period}: the 6x6 eigendecomposition, `damping/damping_arm_lambda` in section 1) and p50 a "
            "cycle that only scales G by sqrt(kappa).\n\n"
        )
    cal = raw.get("fixed_work_calibration")
    tim = raw.get("timer_overhead")
    if cal and tim:
        md += (
            f"The machine's own tail: an empty `Instant` pair costs {us(tim['p50_us'])} us (p50); the same timer around "
            f"fixed work of {us(cal['p50_us'])} us gives p99 {us(cal['p99_us'])}, **p99.9 {us(cal['p99_9_us'])}**, "
            f"max {us(cal['max_us'])} us. Interrupts and host preemption hit a call with a probability "
            "proportional to its length; the per-call minimum over the identical warm sessions removes them and "
            "leaves the code's own cost.\n\n"
        )
    pf = raw.get("page_faults")
    if pf:
        md += (
            f"Page faults: {pf['faults_in_step_calls']} minor faults inside step calls in the first session "
            f"(first use of the recording buffers).\n\n"
        )
    a = raw["all"]
    mins = next((s for s in raw.get("subsets", []) if s["subset"].startswith("per-call min")), None)
    goals.append(["Core step median <= 1 us (10^6 calls of a taught task, all modes)", f"{us(a['p50_us'])} us", met(a["p50_us"] <= GOAL_CORE_MEDIAN_US)])
    p999_ok = a["p99_9_us"] <= GOAL_CORE_P999_US
    note = ""
    if mins:
        note = f"; code's own (per-call min over warm sessions) {us(mins['p99_9_us'])} us, {met(mins['p99_9_us'] <= GOAL_CORE_P999_US)}"
    goals.append(["Core step p99.9 <= 5 us (same 10^6 calls, raw)", f"{us(a['p99_9_us'])} us (max {us(a['max_us'])} us){note}", met(p999_ok)])
    md += (
        f"Goals: median <= 1 us: {us(a['p50_us'])} us, {met(a['p50_us'] <= GOAL_CORE_MEDIAN_US)}; p99.9 <= 5 us: "
        f"{us(a['p99_9_us'])} us, {met(p999_ok)}"
        + (f" (code's own: {us(mins['p99_9_us'])} us)" if mins else "")
        + ".\n"
    )
    if not p999_ok and cal:
        if mins and mins["p99_9_us"] <= GOAL_CORE_P999_US:
            # The code's own tail meets the goal: what is over it is the machine's, added to
            # the longest cycles (a call is hit in proportion to its length).
            md += (
                f"Why missed: the code's own p99.9 is {us(mins['p99_9_us'])} us, within the goal; its longest cycles are "
                f"the recomputing ones (p99 {us(a['p99_us'])} us: one cycle in `damping_update_period` recomputes the "
                "damping's 6x6 eigendecomposition), and on this shared VM (no isolated core) interrupts and host "
                f"preemption add to them (fixed work of {us(cal['p50_us'])} us has p99.9 {us(cal['p99_9_us'])} us here).\n"
            )
        else:
            md += (
                f"Why missed: fixed work of {us(cal['p50_us'])} us has p99.9 {us(cal['p99_9_us'])} us on this machine; "
                + (f"the code's own p99.9 is {us(mins['p99_9_us'])} us, over the goal itself.\n" if mins else
                   "the per-call minimum was not measured, so the code's share is not separated.\n")
            )
    return md + "\n", goals


def strip_heading(fragment: str) -> str:
    lines = fragment.strip().splitlines()
    if lines and lines[0].startswith("#"):
        lines = lines[1:]
    return "\n".join(lines).strip() + "\n"


def run_meta_line(name: str) -> str:
    meta = load(f"{name}_run")
    if not meta:
        return ""
    return (
        f"- Run by run_all {meta['date']}: `{meta['command']}` ({meta['wall_s']:.0f} s wall, exit {meta['exit_code']}); "
        f"load average {meta['load_before']} before, {meta['load_after']} after{cpu_note(meta)}\n\n"
    )


def fragment(name: str) -> str:
    try:
        return strip_heading((RESULTS / f"{name}.md").read_text(encoding="utf-8"))
    except OSError:
        return ""


def python_section(py: dict[str, Any] | None, core: dict[str, Any] | None) -> tuple[str, list[list[str]]]:
    goals: list[list[str]] = []
    md = "## 3. Python overhead: `Controller.step()` with numpy inputs (`benches/bench_python_step.py`)\n\n"
    if not py:
        return md + "Not run.\n\n", goals
    md += run_meta_line("python_step") + fragment("python_step") + "\n"
    r = py["results"]
    rust = (core or {}).get("benches", {}).get("controller_step/guided")
    s = r.get("step", {})
    if rust and s:
        rust_us = rust["median_ns"] / 1e3
        md += (
            f"Against Rust: the Python `step` median {us(s['median_us'])} us on this guided session vs "
            f"`controller_step/guided` {us(rust_us)} us in criterion: the binding (argument conversion, "
            f"the `StepRecord`) costs about **{us(s['median_us'] - rust_us)} us** per call "
            f"(`step_into`: {us(r['step_into']['median_us'] - rust_us)} us). The sessions differ "
            "(point-mass plant here, the tests' rigid body there), so this is an estimate.\n\n"
        )
    for name in ("step", "step_into"):
        if name in r:
            goals.append(
                [f"Python `{name}` median <= 3 us (replayed guided session)", f"{us(r[name]['median_us'])} us", met(r[name]["median_us"] <= GOAL_PY_MEDIAN_US)]
            )
    sr = r.get("step_robot (7 DoF)")
    if sr:
        md += (
            f"`step_robot` (7-DoF joint-space inputs; the core also maps them to the task space, `task_space_7` in "
            f"section 1) is not the goal's call: {us(sr['median_us'])} us at the median.\n\n"
        )
    return md, goals


def baseline_section(bl: dict[str, Any] | None) -> str:
    md = "## 4. Plain NumPy implementation of the same step (`benches/bench_baseline.py`)\n\n"
    if not bl:
        return md + "Not run.\n\n"
    return md + run_meta_line("baseline") + fragment("baseline") + "\n"


def peers_section(pe: dict[str, Any] | None, core: dict[str, Any] | None) -> tuple[str, list[list[str]]]:
    goals: list[list[str]] = []
    md = "## 5. Peers: movement_primitives and pydmps (`benches/bench_peers.py`)\n\n"
    skipped = load("peers_skipped")
    if skipped and (not pe or skipped.get("date", "") >= (load("peers_run") or {}).get("date", "")):
        md += f"Skipped {skipped['date']}: {skipped['reason']}.\n\n"
        if not pe:
            return md, goals
        md += "Earlier results:\n\n"
    if not pe:
        return md + "Not run.\n\n", goals
    md += run_meta_line("peers") + fragment("peers") + "\n"
    g = pe.get("goals") or {}
    if g:
        s, f, a = (
            g["step_speedup_vs_movement_primitives"],
            g["fit_speedup_vs_movement_primitives"],
            g["better_rms_accuracy_than_movement_primitives"],
        )
        pa = pe["results"][0]
        mp = next(r for r in pe["results"] if r["library"].startswith("movement_primitives") and "default" in r["step_variant"])
        goals.append(["DMP step >= 20x faster than movement_primitives CartesianDMP (Python step, median)",
                      f"{s['value']:.0f}x ({us(pa['step']['median_us'])} vs {us(mp['step']['median_us'])} us)", met(s["met"])])
        goals.append(["DMP fit >= 100x faster than movement_primitives (6 s demonstration)",
                      f"{f['value']:.0f}x ({pa['fit_s'] * 1e3:.2f} vs {mp['fit_s'] * 1e3:.0f} ms)", met(f["met"])])
        goals.append(["... at better rollout accuracy (RMS position and orientation)",
                      f"{pa['accuracy']['rms_pos_um']:.2g} vs {mp['accuracy']['rms_pos_um']:.3g} um, "
                      f"{pa['accuracy']['rms_rot_mrad']:.2g} vs {mp['accuracy']['rms_rot_mrad']:.2g} mrad", met(a["met"])])
        rust = (core or {}).get("benches", {}).get("dmp/step")
        if rust:
            md += (
                f"The Rust `CartesianDmp::step` alone (criterion `dmp/step`) takes {t_ns(rust['median_ns'])}, "
                f"{mp['step']['median_us'] * 1e3 / rust['median_ns']:.0f}x less than movement_primitives' step; the "
                "Python figure above includes the binding and four fresh arrays per call.\n\n"
            )
    return md, goals


def closed_loop_section(cl: dict[str, Any] | None, wc: dict[str, Any] | None) -> tuple[str, list[list[str]]]:
    goals: list[list[str]] = []
    md = "## 6. Closed loop: pick-and-place (MuJoCo + Pinocchio + controller + operator) (`benches/bench_closed_loop.py`)\n\n"
    if not cl:
        return md + "Not run.\n\n", goals
    info = cl["machine"]
    md += run_meta_line("closed_loop")
    pk = ", ".join(f"{k} {v}" for k, v in info["packages"].items())
    md += f"- Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}; {pk}\n"
    md += f"- Command: `{info['command']}`; load average {info['load_average_at_start']} at start, {cl.get('load_average_at_end')} at end\n\n"
    rtf = cl.get("rtf")
    if rtf:
        md += "### Real-time factor\n\n"
        md += table(
            ["run", "simulated s", "loop wall s", "us per step", "real-time factor"],
            [[str(i + 1), f"{o['steps'] / 1000:g}", f"{o['loop_wall_s']:.2f}", f"{o['us_per_step']:.1f}", f"{o['real_time_factor']:.1f}x"]
             for i, o in enumerate(rtf["runs"])],
        )
        md += (
            f"\n\n`run_pick_and_place(fixtures=True, seed=0, duration_s={rtf['duration_s']:g})`, simulated seconds per wall "
            f"second of the loop (setup and metrics excluded): median **{rtf['rtf_median']:.1f}x** (min {rtf['rtf_min']:.1f}, "
            f"max {rtf['rtf_max']:.1f}); {rtf['us_per_step_median']:.0f} us per 1 ms step. Goal >= {GOAL_RTF:g}x: "
            f"{met(rtf['met'])}; aim {AIM_RTF:g}x: {met(rtf['aim_met'])}.\n\n"
        )
        rp = cl.get("rtf_practised")
        if rp and rp.get("runs"):
            o = rp["runs"][0]
            tta = o.get("time_to_autonomy_s")
            md += (
                f"With the practised operator (`timing_std = 0`, as in `run_modification`), one {rp['duration_s']:g} s run"
                + (f" that reaches autonomy at {tta:.1f} s" if tta is not None else " (autonomy not reached)")
                + f": **{o['real_time_factor']:.1f}x** real time ({o['us_per_step']:.0f} us per step).\n\n"
            )
        ab = load("native_dynamics_ab")
        if ab and ab.get("native") and ab.get("python"):
            na, py_ = ab["native"], ab["python"]
            md += (
                f"The native dynamics path against Pinocchio's Python bindings (`{ab['machine']['command']}`, "
                f"{ab.get('date', '')}; {ab['runs']} alternating pairs of {ab['duration_s']:g} s runs, the two runs of a "
                f"pair identical to the last bit): median **{na['median']:.0f} us** a step native "
                f"({na['min']:.0f}-{na['max']:.0f}) against **{py_['median']:.0f} us** with the Python bindings "
                f"({py_['min']:.0f}-{py_['max']:.0f}), {1000.0 / na['median']:.1f}x against {1000.0 / py_['median']:.1f}x "
                f"real time; `Dynamics.compute` alone {statistics.median(ab['compute_native_us']):.1f} us against "
                f"{statistics.median(ab['compute_python_us']):.1f} us.\n\n"
            )
        lab = load("native_loop_ab")
        if lab and lab.get("native") and lab.get("python"):
            na, py_ = lab["native"], lab["python"]
            sp = lab.get("native_split") or {}
            parts = sp.get("parts_us_per_step") or {}
            md += (
                f"The native loop (`SimConfig.native_loop`, the default above: the steps run natively, the simulated "
                f"person's included, in `progauto._core._LoopKernel.run`, which returns to Python only for events) "
                f"against the Python loop (`{lab['machine']['command']}`, "
                f"{lab.get('date', '')}; {lab['runs']} alternating pairs of {lab['duration_s']:g} s runs, the two runs of a pair "
                f"identical to the last bit): median **{na['median']:.0f} us** a step ({na['min']:.0f}-{na['max']:.0f}) "
                f"against **{py_['median']:.0f} us** ({py_['min']:.0f}-{py_['max']:.0f}), {1000.0 / na['median']:.1f}x "
                f"against {1000.0 / py_['median']:.1f}x real time."
            )
            if parts:
                md += (
                    f" One {sp['duration_s']:g} s native run, {sp['us_per_step']:.0f} us a step: `_LoopKernel.run` "
                    f"{parts.get('_LoopKernel.run', 0):.1f} us ({sp.get('run_calls', 0)} returns to Python; of which "
                    f"MuJoCo's own `mj_step` {sp['mujoco_step_us']:.1f} us), the loop body's Python at the returns "
                    f"{sp['rest_us_per_step']:.1f} us."
                )
                kp = sp.get("kernel_parts_us_per_step") or {}
                if kp:
                    md += " Inside `_LoopKernel.run`, by its own clock (`set_timing`), a step: " + "; ".join(
                        f"{name} {v:.1f} us" for name, v in kp.items()
                    ) + "."
            md += "\n\n"
        goals.append(["Closed loop >= 20x real time (aim 50x)",
                      f"{rtf['rtf_median']:.1f}x (min {rtf['rtf_min']:.1f}, max {rtf['rtf_max']:.1f})",
                      met(rtf["met"]) + ("" if not rtf["met"] else f"; aim 50x {met(rtf['aim_met'])}")])
    pr = cl.get("profile")
    if pr:
        md += "### Where the time goes per step\n\n"
        rows = []
        for k, v in pr["parts"].items():
            rows.append([k, f"{v['us_per_step']:.1f}", f"{v['share'] * 100:.0f} %",
                         us(v["median_us"]) if v["median_us"] is not None else "",
                         us(v["p99_us"]) if v["p99_us"] is not None else "",
                         us(v["max_us"]) if v["max_us"] is not None else ""])
        md += table(["part of one loop iteration", "us per step (mean)", "share", "median us", "p99 us", "max us"], rows)
        ins = pr["instrumentation"]
        # The uninstrumented Python loop: native_loop_ab.py's Python-loop runs (the
        # real-time-factor runs above are the native loop).
        py_loop = (load("native_loop_ab") or {}).get("python") or {}
        diff = pr["us_per_step"] - py_loop["median"] if py_loop.get("median") else None
        cost = (
            f"{diff:.1f} us per step more than the uninstrumented Python-loop runs above"
            if diff is not None and diff >= 0.5
            else "less than the run-to-run spread of the uninstrumented Python-loop runs above"
            if diff is not None
            else f"~{ins['estimated_us_per_step']:.1f} us per step by a micro-benchmark of the wrappers"
        )
        md += (
            f"\n\nA {pr['duration_s']:g} s run through the unchanged `progauto.sim.simulate` in its Python loop "
            "(`SimConfig.native_loop=False`; the native loop runs all these parts natively, in `_LoopKernel.run`, "
            "split above) with the parts timed by thin "
            f"wrappers (subclasses of `Dynamics`, `Operator`, `Plant` and a proxy of the `Controller` put into "
            f"`progauto.sim`): {pr['us_per_step']:.1f} us per step, {pr['real_time_factor_instrumented']:.1f}x real time; "
            f"the instrumentation costs {cost}, mostly counted in the rest. "
            "\"The rest\" is the loop body's own Python in `sim.py`: `J @ qd`, copies into the "
            "result arrays, the constraint-force mapping (`task_force`), the unmodelled wrench (`unmodelled_wrench`), the gripper and feeder logic.\n\n"
        )
        top = pr.get("cprofile_top") or []
        if top:
            md += (
                f"cProfile of a {pr.get('cprofile_duration_s', 0):g} s run of the native loop (the loop only: from "
                "its set-up to the result), top functions by own time. cProfile slows every Python call, so the "
                "shares lean toward Python-heavy code; the loop body's own lines are not in it (see \"the rest\" above):\n\n"
            )
            md += table(
                ["function", "calls per step", "own us per step", "share"],
                [[f"`{r['function']}`", f"{r['calls_per_step']:.2g}", f"{r['tottime_us_per_step']:.1f}", f"{r['share_of_profiled'] * 100:.1f} %"] for r in top],
            )
            md += "\n\n"
        lab = load("native_loop_ab") or {}
        sp = lab.get("native_split") or {}
        if rtf and not rtf["met"] and sp.get("parts_us_per_step"):
            need = 1e6 / 1000 / GOAL_RTF  # us per step for 20x
            parts = sp["parts_us_per_step"]
            kern, mj = parts.get("_LoopKernel.run", 0.0), sp["mujoco_step_us"]
            md += (
                f"**Why the goal is missed:** 20x real time leaves {need:.0f} us per 1 ms step; the loop takes "
                f"{rtf['us_per_step_median']:.0f} us (median above; {sp['us_per_step']:.0f} us in the split run). "
                f"The native loop, `_LoopKernel.run`, takes {kern:.0f} us of it: MuJoCo's own `mj_step` "
                f"{mj:.0f} us, the rest Pinocchio's dynamics terms (C++), the core's `step_robot`, the simulated "
                f"person and the energy bookkeeping, all compiled; with everything but MuJoCo free, "
                f"{1e3 / max(mj, 1e-9):.0f}x.\n\n"
            )
    mem = cl.get("memory")
    if mem:
        mr, mc = mem["run"], mem["controller"]
        md += "### Memory\n\n"
        md += table(
            ["what", "figure"],
            [
                [f"peak resident set (VmHWM) of a {mr['duration_s']:g} s `run_pick_and_place` (simulation + metrics), fresh interpreter", f"**{mr['peak_rss_mib']:.0f} MiB**"],
                ["... of which after imports (numpy, mujoco, pinocchio) and the robot load", f"{mr['rss_after_imports_and_robot_mib']:.0f} MiB"],
                ["... growth during the run (simulation + metrics)", f"{mr['growth_during_run_mib']:.0f} MiB"],
                [f"... the loop's preallocated logs ({mr['steps']} rows x {mr['log_row_floats']} float64)", f"{mr['simulate_preallocated_logs_mib']:.0f} MiB"],
                [f"core per `Controller(Params())`, reserved (VmSize delta over {mc['n']})", f"**{mc['vmsize_kib_per_controller'] / 1024:.2f} MiB**"],
                ["... resident right after creation (VmRSS delta)", f"{mc['rss_kib_per_controller']:.0f} KiB"],
                [f"... the recording buffers: {mc['formula']}, recording_capacity = {mc['recording_capacity']}", f"{mc['recording_bytes_formula'] / 2**20:.2f} MiB ({mc['recording_bytes_formula'] / 1e6:.2f} MB)"],
            ],
        )
        md += (
            "\n\nThe recording buffers dominate the controller's footprint; they are reserved with `Vec::with_capacity` "
            "and become resident only as a demonstration is recorded (at most the reserved size).\n\n"
        )
    pw = cl.get("python_worst_case")
    if pw:
        md += f"### Worst case from Python: {pw['calls']} consecutive `Controller.step` calls of the taught pick-and-place\n\n"
        tta = pw.get("time_to_autonomy_s")
        md += (
            f"The step_robot inputs of a {pw['session_s']:g} s closed-loop session with the practised operator "
            f"({pw['calls_per_session']} calls: " + ", ".join(pw["mode_mix"])
            + (f"; autonomy from {tta:.1f} s, {pw.get('autonomous_segment_ends')} autonomous segment ends" if tta is not None else "; autonomy not reached")
            + "; with the loop's other state-changing calls at their cycles: "
            + ", ".join(f"{n} x `{k}`" for k, n in (pw.get("event_kinds") or {}).items())
            + f") mapped once to the task space with `progauto.task_space`, then replayed {pw['sessions']} times on one "
            f"controller with `reset()` between (as the Rust bench): each `step(dt, p, q, v, f_h, Lambda_x, C_x)` "
            f"(numpy inputs, returns a `StepRecord`) timed alone with `perf_counter_ns` ({pw['timer_overhead_ns']:.0f} ns "
            f"subtracted), GC paused. The first session reproduces the closed loop's F_tau exactly: "
            f"{'yes' if pw['replay_exact'] else 'NO'}; every session ends in the same state: "
            f"{'yes' if pw['sessions_identical_state'] else 'NO'}. {pw['transition_cycles_per_session']} transition cycles "
            f"per session. Microseconds.\n\n"
        )
        rows = [[k, f"{v['n']}", us(v["mean_us"]), us(v["median_us"]), us(v["p99_us"]), us(v["p999_us"]), us(v["p9999_us"]), us(v["max_us"])]
                for k, v in pw["subsets"].items()]
        sr = pw.get("step_robot")
        if sr:
            for k in ("all", "per-call min"):
                if k in sr:
                    v = sr[k]
                    rows.append([f"`step_robot` (joint space, as the loop calls it): {k}", f"{v['n']}", us(v["mean_us"]), us(v["median_us"]),
                                 us(v["p99_us"]), us(v["p999_us"]), us(v["p9999_us"]), us(v["max_us"])])
        md += table(["subset", "calls", "mean", "p50", "p99", "p99.9", "p99.99", "max"], rows) + "\n\n"
        md += "Mode mix: " + ", ".join(f"{k} {v * 100:.2f} %" for k, v in pw["mode_mix"].items()) + ".\n\n"
        a = pw["subsets"]["all"]
        goals.append(["Python `step` median <= 3 us (10^6 calls of the taught pick-and-place)", f"{us(a['median_us'])} us (p99.9 {us(a['p999_us'])}, max {us(a['max_us'])} us)", met(a["median_us"] <= GOAL_PY_MEDIAN_US)])
        if wc and wc.get("raw"):
            r = wc["raw"]["all"]
            md += (
                f"Against Rust (section 2, a different task on the rigid body): p50 {us(r['p50_us'])} us, p99.9 {us(r['p99_9_us'])} us there; "
                f"p50 {us(a['median_us'])} us, p99.9 {us(a['p999_us'])} us here.\n\n"
            )
    return md, goals


def write_report(out: Path) -> None:
    core, wc = load("core"), load("worst_case")
    py, bl, pe, cl = load("python_step"), load("baseline"), load("peers"), load("closed_loop")
    try:
        import progauto

        period = int(progauto.Params().damping_update_period)
    except Exception:  # noqa: BLE001
        period = None
    sections = []
    goals: list[list[str]] = []
    s, g = core_section(core, period)
    sections.append(s)
    goals += g
    s, g = worst_case_section(wc, period)
    sections.append(s)
    goals += g
    s, g = python_section(py, core)
    sections.append(s)
    goals += g
    sections.append(baseline_section(bl))
    s, g = peers_section(pe, core)
    sections.append(s)
    goals += g
    s, g = closed_loop_section(cl, wc)
    sections.append(s)
    goals += g
    # Order the summary as the issue lists the goals.
    order = ["Core", "Python", "DMP", "...", "Closed"]
    goals.sort(key=lambda r: next((i for i, p in enumerate(order) if r[0].startswith(p)), len(order)))
    m = machine()
    head = (
        "# Benchmarks\n\n"
        "Generated by `python benches/run_all.py` (all benchmarks, ~3 min on this machine; `--only "
        "core,worst_case,python,baseline,peers,closed_loop` for a subset, `--quick` for a smoke test, "
        "`--report-only` to rewrite this file from `benches/results/`). The peers are installed only for the "
        "benchmark: `pip install .[bench]`. Every section states its machine, versions, command and the load "
        "average: the machine is a shared 2-vCPU VM, and other work on it only ever adds time. No timing "
        "assertion is part of the test suite.\n\n"
        f"Machine: {m['cpu']}, {m['cores']} cores"
        + (f", {m['mem_gib']:.0f} GiB RAM" if m.get("mem_gib") else "")
        + f"; Linux {m['kernel']}. Report written {now()}.\n\n"
        "## Goals\n\n"
        + table(["goal (issue)", "measured", "met?"], goals)
        + "\n\n"
    )
    out.write_text(head + "\n".join(sections).rstrip() + "\n", encoding="utf-8")
    print(f"\nwrote {out}")


# ---------------------------------------------------------------- main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=",".join(ALL), help=f"comma-separated subset of {','.join(ALL)}")
    ap.add_argument("--quick", action="store_true", help="tiny settings: a smoke test, not figures to publish")
    ap.add_argument("--report-only", action="store_true", help="only rewrite the report from benches/results/")
    ap.add_argument("--output", default=str(ROOT / "BENCHMARKS.md"), help="report path (default BENCHMARKS.md)")
    args = ap.parse_args()
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in only if s not in ALL]
    if unknown:
        ap.error(f"unknown benchmark(s) {unknown}; choose from {', '.join(ALL)}")
    t0 = time.perf_counter()
    if not args.report_only:
        print(f"machine: {machine()}; load average {loadavg()}")
        q = args.quick
        if "core" in only:
            run_core(q)
        if "worst_case" in only:
            run_worst_case(q)
        if "python" in only:
            run_python_script("python_step", "bench_python_step.py", ["--calls", "10000"] if q else [])
        if "baseline" in only:
            run_python_script("baseline", "bench_baseline.py", ["--calls", "3000", "--core-calls", "10000"] if q else [])
        if "peers" in only:
            ok, why = peers_available()
            if ok:
                if (RESULTS / "peers_skipped.json").exists():
                    (RESULTS / "peers_skipped.json").unlink()
                run_python_script("peers", "bench_peers.py", [])
            else:
                print(f"\npeers skipped: {why}")
                save("peers_skipped", {"date": now(), "reason": why})
        if "closed_loop" in only:
            run_python_script("closed_loop", "bench_closed_loop.py", ["--quick"] if q else [])
            run_python_script(
                "native_dynamics_ab", "native_dynamics_ab.py", ["--runs", "1", "--duration", "2"] if q else []
            )
            run_python_script("native_loop_ab", "native_loop_ab.py", ["--runs", "1", "--duration", "2"] if q else [])
    write_report(Path(args.output))
    print(f"run_all: {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
