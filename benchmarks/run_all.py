"""Run every benchmark of this folder quickly and print one summary table.

    python benchmarks/run_all.py [--timeout 600] [--skip NAME ...] [--logs DIR] [--verbose]

Each script runs in its own process with small arguments (the figures are rougher than a
full run's, but every number is measured here and now); a script this file does not know
runs with its defaults. The figures are read from the scripts' printed output, so a script
that fails or changes its format shows "n/a" and the rest still report. Last, a tiny sweep
of 4 runs (2 methods x 2 seeds, 200 steps, 2 workers) is timed in runs per hour: with runs
this short it mostly measures the cost of a fresh worker process per run.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
TMP = "{tmp}"  # replaced by a temporary folder

QUICK_ARGS: dict[str, list[str]] = {
    "env_speed.py": ["--steps", "2000", "--resets", "30", "--plans", "30", "--scene-resets", "2"],
    "agent_speed.py": ["--repeats", "10", "--steps", "2000", "--buffer", "2000", "--pool", "500"],
    "critic_quality.py": ["--states", "30", "--no-llamacpp"],
    "critic_speed.py": ["--queries", "60", "--no-llama"],
    "vias_vs_tdqn.py": ["--seeds", "1", "--steps", "500", "--out", f"{TMP}/vias-vs-tdqn"],
}
NUMBER = r"([0-9]+(?:\.[0-9]+)?)"

Row = tuple[str, str, str]  # (benchmark, figure, value)


# -- reading the scripts' output ----------------------------------------------------------
def parse_env_speed(text: str) -> list[Row]:
    rows = []
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 10 and parts[0] in ("setup-table", "prepare-food", "turn-on-tv"):
            try:
                step_us = float(parts[2])
            except ValueError:
                continue
            rows.append(("env_speed", f"environment steps/s, {parts[0]} ({parts[1]})",
                         f"{1e6 / step_us:,.0f}"))
    return rows


def parse_agent_speed(text: str) -> list[Row]:
    rows = []
    match = re.search(r"\[distinct\] vias update, packed GRU\s+" + NUMBER + r"\s+\[\s*" + NUMBER,
                      text) or re.search(r"\[distinct\] vias update[^\n]*?\s" + NUMBER
                                         + r"\s+\[\s*" + NUMBER, text)
    if match:
        rows.append(("agent_speed", "TDQN update, batch 64 (ms, wall / CPU)",
                     f"{float(match[1]):.2f} / {float(match[2]):.2f}"))
    match = re.search(r"select one state: vias\s+" + NUMBER, text)
    if match:
        rows.append(("agent_speed", "action selection, one state (ms)", f"{float(match[1]):.2f}"))
    section = text.split("environment steps per second", 1)
    if len(section) == 2:
        match = re.search(NUMBER + r" steps/s", section[1])
        if match:
            rows.append(("agent_speed", "training run, environment steps/s (updates included)",
                         f"{float(match[1]):,.0f}"))
    return rows


def parse_critic_speed(text: str) -> list[Row]:
    rows = []
    match = re.search(r"minilm: cold " + NUMBER + r" ms/query.*?cold " + NUMBER
                      + r" ms/query \(batch 32\), warm " + NUMBER, text)
    if match:
        rows.append(("critic_speed", "minilm ms/query: cold / cold batch 32 / warm",
                     f"{float(match[1]):.2f} / {float(match[2]):.2f} / {float(match[3]):.3f}"))
    match = re.search(r"cache: miss\+store " + NUMBER + r" ms/query, hit " + NUMBER, text)
    if match:
        rows.append(("critic_speed", "cache ms/query: miss+store / hit",
                     f"{float(match[1]):.3f} / {float(match[2]):.3f}"))
    return rows


def parse_critic_quality(text: str) -> list[Row]:
    found: dict[str, list[tuple[float, float, float]]] = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 8 and parts[1] in ("setup-table", "prepare-food", "turn-on-tv"):
            try:
                top1, spearman, ms = float(parts[3]), float(parts[4]), float(parts[6])
            except ValueError:
                continue
            found.setdefault(parts[0], []).append((top1, spearman, ms))
    rows = []
    for critic, values in found.items():
        top1 = statistics.mean(v[0] for v in values)
        spearman = statistics.mean(v[1] for v in values)
        ms = statistics.mean(v[2] for v in values)
        rows.append(("critic_quality", f"{critic}: top-1 / Spearman vs Q* / ms per query",
                     f"{top1:.2f} / {spearman:.2f} / {ms:.1f}"))
    return rows


def parse_vias_vs_tdqn(text: str) -> list[Row]:
    rows = []
    for line in text.splitlines():
        if line.startswith("steps to"):
            level, _, rest = line.partition(":")
            rows.append(("vias_vs_tdqn", level.strip() + " (1 seed, 500 steps)", rest.strip()))
    return rows


PARSERS: dict[str, Callable[[str], list[Row]]] = {
    "env_speed.py": parse_env_speed,
    "agent_speed.py": parse_agent_speed,
    "critic_speed.py": parse_critic_speed,
    "critic_quality.py": parse_critic_quality,
    "vias_vs_tdqn.py": parse_vias_vs_tdqn,
}


# -- running ------------------------------------------------------------------------------
def run_script(path: Path, args: list[str], timeout: float) -> tuple[str, str, float]:
    """(status, output, seconds) of one benchmark script."""
    environment = dict(os.environ, PYTHONUNBUFFERED="1", HF_HUB_OFFLINE="1")
    started = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, str(path), *args], cwd=ROOT, env=environment,
                              capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired as error:
        output = error.stdout or ""
        output = output.decode() if isinstance(output, bytes) else output
        return f"timed out after {timeout:.0f}s", output, time.perf_counter() - started
    seconds = time.perf_counter() - started
    status = "ok" if done.returncode == 0 else f"exit {done.returncode}"
    output = done.stdout + (f"\n[stderr]\n{done.stderr}" if done.returncode else "")
    return status, output, seconds


def time_sweep(folder: Path) -> tuple[str, str, float]:
    """Runs per hour of a tiny 4-run sweep on 2 worker processes."""
    sys.path.insert(0, str(ROOT / "src"))
    from vias.experiments.grid import SweepSpec
    from vias.experiments.sweep import run_sweep

    overrides = {"hidden_size": 32, "embedding_dim": 16, "batch_size": 16,
                 "learning_starts": 40, "target_sync_every": 50, "buffer_size": 2000,
                 "per_beta_steps": 200, "vis_observations": 30, "vis_updates": 20,
                 "vis_batch": 8, "eval_every": 100, "eval_episodes": 3,
                 "checkpoint_every": 100}
    spec = SweepSpec.create(tasks="setup-table", methods="tdqn,tdqn-vias", critics="oracle",
                            seeds="0-1", steps=200, overrides=overrides)
    started = time.perf_counter()
    summary = run_sweep(spec, folder, workers=2)
    seconds = time.perf_counter() - started
    if summary.failed:
        return "failed", "; ".join(summary.failed.values()), seconds
    rate = len(summary.done) / seconds * 3600.0
    return "ok", f"{rate:,.0f} runs/hour ({len(summary.done)} runs in {seconds:.1f}s)", seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per script")
    parser.add_argument("--skip", action="append", default=[], metavar="NAME",
                        help="a script to leave out (env_speed or env_speed.py; repeatable)")
    parser.add_argument("--no-sweep", action="store_true", help="do not time the tiny sweep")
    parser.add_argument("--logs", help="write each script's output to DIR/<script>.log")
    parser.add_argument("--verbose", action="store_true", help="echo each script's output")
    args = parser.parse_args()
    skipped = {name if name.endswith(".py") else f"{name}.py" for name in args.skip}
    scripts = sorted(p for p in HERE.glob("*.py") if p.name != Path(__file__).name)
    logs = Path(args.logs) if args.logs else None
    if logs:
        logs.mkdir(parents=True, exist_ok=True)
    rows: list[Row] = []
    statuses: list[tuple[str, str, float]] = []
    with tempfile.TemporaryDirectory(prefix="vias-bench-") as tmp:
        for script in scripts:
            if script.name in skipped:
                statuses.append((script.name, "skipped", 0.0))
                continue
            quick = [a.replace(TMP, tmp) for a in QUICK_ARGS.get(script.name, [])]
            print(f"running {script.name} {' '.join(quick)}".rstrip(), flush=True)
            status, output, seconds = run_script(script, quick, args.timeout)
            if script.name not in QUICK_ARGS:
                status += ", default arguments"
            statuses.append((script.name, status, seconds))
            if logs:
                (logs / f"{script.stem}.log").write_text(output, encoding="utf-8")
            if args.verbose:
                print(output)
            parse = PARSERS.get(script.name)
            found = []
            if parse is not None:
                try:
                    found = parse(output)
                except Exception as error:  # a changed output format must not stop the rest
                    found = [(script.stem, "parse error", str(error))]
            if not found and parse is not None:
                found = [(script.stem, "(no figures found in the output)", "n/a")]
            rows += found
        if not args.no_sweep:
            print("timing a tiny sweep (4 runs, 2 workers)", flush=True)
            try:
                status, text, seconds = time_sweep(Path(tmp) / "sweep")
            except Exception as error:
                status, text, seconds = "failed", f"{type(error).__name__}: {error}", 0.0
            statuses.append(("sweep (4 tiny runs)", status, seconds))
            rows.append(("sweep", "tiny runs, 2 workers, a process per run", text))
    print()
    print(f"{'benchmark':<22} {'status':<28} {'seconds':>8}")
    for name, status, seconds in statuses:
        print(f"{name:<22} {status:<28} {seconds:8.1f}")
    print()
    width = max((len(r[1]) for r in rows), default=10)
    print(f"{'benchmark':<16} {'figure':<{width}}  value")
    print("-" * (18 + width + 20))
    for bench, figure, value in rows:
        print(f"{bench:<16} {figure:<{width}}  {value}")
    failed = [s for s in statuses if s[1].split(",")[0] not in ("ok", "skipped")]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
