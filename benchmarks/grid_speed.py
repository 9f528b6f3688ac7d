"""What a run costs, where its time goes, and how long the paper's 10-seed grid takes.

    python benchmarks/grid_speed.py [--baseline 8fec61a] [--task prepare-food] [--steps 3000]
                                    [--method tdqn-vias] [--critic oracle:0.05]
                                    [--repeats 1] [--parallel] [--this-args "..."]
                                    [--grid-steps 2000]
                                    [--reference-steps 2000]
                                    [--skip-headline] [--skip-baseline] [--skip-grid]
                                    [--skip-reference]

1. The default TDQN+VIAS run (``--task``, oracle:0.05, ``--steps``, seed 0, every other
   setting at its default; ``--method`` and ``--critic`` for another run) on this code and
   on the code of commit ``--baseline`` (exported with ``git archive`` into a temporary
   folder), each in a fresh process with a fresh
   critic cache, one after the other (``--repeats`` times, alternating; with ``--parallel``
   both at once, one process a core, so each pair shares the machine's load): CPU seconds of the
   process (user + system, imports included) and the ratio. Then the split of this code's
   run: CPU seconds per phase (VIS collection, VIS updates, acting, environment, TD updates,
   evaluation, critic, checkpoints; ``vias.train.timing``). ``--this-args`` adds
   ``vias train`` options to this code's run alone: the baseline's own defaults set in this
   code (``--this-args "--vis-observations 1500 --vis-rounds 3 --vis-round-observations
   500"`` gives it 8fec61a's VIS sizes), so the pair does the same work.
2. The paper's 10-seed grid of 270 training runs (per task: TDQN; TDQN+RS, +VIS, +VAS, +VIAS with
   minilm; TDQN+VIAS and LLM-greedy with oracle:0.05; TDQN+VIAS with oracle:0.1 and with the
   random critic; 10 seeds, 20,000 steps, evaluation every 1,000 steps on 10 episodes)
   extrapolated to 2 cores: one short run (``--grid-steps``) of each kind on ``--task``
   gives its fixed cost (everything up to the step-0 evaluation: VIS) and its cost per step;
   a 20,000-step run costs fixed + 20,000 x per step; VIS is computed once for TDQN+VIS and
   TDQN+VIAS of one (task, critic, seed), as ``vias sweep`` shares it; the other tasks are
   taken to cost what ``--task`` costs, and two workers to share the work evenly. Then the
   estimate split by phase: VIS's as timed, the rest of the cost per step as the short runs'
   other phases (the critic's cut to its queries after step 0).
3. Whole TDQN runs (``--reference-steps``) against the reference TDQN encoder (four
   ``nn.GRU`` over four strings: goal, room, what is held, previous action; embedding 128,
   hidden 128) in this process, in CPU seconds: both share the heads, the loss, the replay
   and the loop, so the ratio is what the encoder costs in a real run.

Figures depend on the machine and on what else it runs: compare the ratios of one run.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from vias.agent import learner as learner_module
from vias.agent.mentions import MARKERS
from vias.agent.network import TDQNNetwork
from vias.experiments.sweep import format_duration
from vias.train.timing import PHASES

ROOT = Path(__file__).resolve().parent.parent
GRID_SEEDS = 10
GRID_STEPS = 20_000
GRID_TASKS = 3
CORES = 2
# The child imports vias from the src it is given, ahead of an installed (editable) vias, and
# says so if it did not: a baseline that silently ran this code would compare it with itself.
RUNNER = """import os, sys
src = os.environ["VIAS_BENCHMARK_SRC"]
sys.path.insert(0, src)
import vias
if not os.path.realpath(vias.__file__).startswith(os.path.realpath(src) + os.sep):
    sys.exit(f"imported vias from {vias.__file__}, not from {src}")
from vias.cli import main
sys.exit(main(sys.argv[1:]))"""


@dataclass
class RunCost:
    cpu: float  # CPU seconds of the whole process
    result: dict  # the run's result.json
    metrics: list[dict]  # its metrics.csv rows


def run_in_child(src: Path, out: Path, train_args: list[str]) -> RunCost:
    """``vias train`` of the code in ``src`` in a fresh process with a fresh critic cache."""
    out = out.resolve()  # the child runs in ``out``: a relative path would nest
    src = Path(src).resolve()  # likewise (a relative PYTHONPATH fell back to the installed vias)
    if not (src / "vias" / "__init__.py").is_file():
        raise SystemExit(f"{src} holds no vias package to run")
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(src), "VIAS_BENCHMARK_SRC": str(src),
           "VIAS_CACHE_DIR": str(out / "cache")}
    log = out / "log.txt"
    with open(log, "w") as handle:
        child = subprocess.Popen(
            [sys.executable, "-c", RUNNER, "train", *train_args, "--out", str(out / "run"),
             "--quiet"], env=env, stdout=handle, stderr=subprocess.STDOUT, cwd=out,
        )
        _, status, usage = os.wait4(child.pid, 0)
    if status != 0:
        raise SystemExit(f"the run in {out} failed; its output:\n{log.read_text()[-3000:]}")
    result = json.loads((out / "run" / "result.json").read_text())
    with open(out / "run" / "metrics.csv") as handle:
        metrics = list(csv.DictReader(handle))
    return RunCost(usage.ru_utime + usage.ru_stime, result, metrics)


def export_commit(commit: str, into: Path) -> Path:
    """The ``src`` folder of ``commit``, from ``git archive``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", commit, "src"],
                             capture_output=True, check=False)
    if archive.returncode != 0:
        raise SystemExit(f"git archive {commit}: {archive.stderr.decode().strip()} (is this a "
                         "clone with that commit? pass --skip-baseline otherwise)")
    into.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive.stdout, check=True)
    return into / "src"


def headline(args, root: Path) -> RunCost:
    train_args = ["--task", args.task, "--method", args.method, "--critic", args.critic,
                  "--steps", str(args.steps), "--seed", "0"]
    print(f"1. default {args.method} run: {args.task}, {args.critic}, {args.steps} steps, "
          "seed 0; CPU seconds of the process")
    baseline_src = None if args.skip_baseline else export_commit(args.baseline, root / "base")
    this_args = train_args + shlex.split(args.this_args)
    if args.this_args:
        print(f"   this code also with: {args.this_args}")
    ours, theirs = [], []
    if args.parallel and baseline_src is not None:
        print("   the two codes at once, one process a core")
    for repeat in range(args.repeats):
        mine = (ROOT / "src", root / f"new-{repeat}", this_args)
        base = (baseline_src, root / f"base-{repeat}", train_args)
        if args.parallel and baseline_src is not None:
            with ThreadPoolExecutor(2) as pool:
                pair = [pool.submit(run_in_child, *mine), pool.submit(run_in_child, *base)]
                ours.append(pair[0].result())
                theirs.append(pair[1].result())
        else:
            ours.append(run_in_child(*mine))
            if baseline_src is not None:
                theirs.append(run_in_child(*base))
        print(f"   this code      {ours[-1].cpu:7.1f} s   final success "
              f"{float(ours[-1].metrics[-1]['success_rate']):.2f}", flush=True)
        if baseline_src is not None:
            print(f"   {args.baseline:<14} {theirs[-1].cpu:7.1f} s   final success "
                  f"{float(theirs[-1].metrics[-1]['success_rate']):.2f}", flush=True)
    new_cpu = min(run.cpu for run in ours)
    if theirs:
        old_cpu = min(run.cpu for run in theirs)
        print(f"   ratio, {args.baseline} / this code: x{old_cpu / new_cpu:.2f} "
              f"(the fastest of {args.repeats} each)")
    split = ours[0].result["cpu_seconds"]
    total = sum(split.values())
    print(f"   where this code's run spends its CPU ({total:.1f} s in the phases; the rest of "
          f"the {ours[0].cpu:.1f} s is start-up)" + (f", and {args.baseline}'s:" if theirs
                                                     else ":"))
    # a baseline older than the phase timer (8fec61a) records no split
    base_split = theirs[0].result.get("cpu_seconds", {}) if theirs else {}
    for phase in PHASES:
        line = f"     {phase:<15} {split[phase]:7.1f} s  {100 * split[phase] / total:5.1f} %"
        if phase in base_split:
            old_phase = base_split[phase]
            ratio = f"x{old_phase / split[phase]:5.2f}" if split[phase] > 0 else "     -"
            line += f"   {old_phase:7.1f} s  {ratio}"
        print(line)
    return ours[0]


# (method, critic, whether its VIS is shared with the run before it), per task and seed
GRID = [
    ("tdqn", "none", False),
    ("tdqn-rs", "minilm", False),
    ("tdqn-vas", "minilm", False),
    ("tdqn-vis", "minilm", False),
    ("tdqn-vias", "minilm", True),  # VIS of tdqn-vis, minilm: shared
    ("tdqn-vias", "oracle:0.05", False),
    ("llm-greedy", "oracle:0.05", False),
    ("tdqn-vias", "oracle:0.1", False),
    ("tdqn-vias", "random", False),
]


def fixed_and_per_step(run: RunCost) -> tuple[float, float]:
    """CPU seconds up to the step-0 evaluation, and per environment step after it."""
    rows = run.metrics
    start, end = float(rows[0]["cpu_seconds"]), float(rows[-1]["cpu_seconds"])
    steps = int(rows[-1]["step"])
    return start, (end - start) / steps if steps else 0.0


def grid(args, root: Path) -> None:
    print(f"2. the 10-seed paper grid, extrapolated from one {args.grid_steps}-step run of "
          f"each kind on {args.task}:")
    run_of: dict[tuple[str, str], RunCost] = {}
    total = 0.0
    grid_phases = dict.fromkeys((*VIS_PHASES, "other before 0", *STEP_PHASES), 0.0)
    for method, critic, shared_vis in GRID:
        key = (method, critic)
        if key not in run_of:
            if method == "tdqn-vias" and critic == "oracle:0.1" and \
                    ("tdqn-vias", "oracle:0.05") in run_of:
                run_of[key] = run_of[("tdqn-vias", "oracle:0.05")]  # the same work
            else:
                train_args = ["--task", args.task, "--method", method, "--critic",
                              critic if critic != "none" else "minilm",
                              "--steps", str(args.grid_steps), "--seed", "0"]
                run_of[key] = run_in_child(ROOT / "src", root / f"grid-{method}-{critic}",
                                           train_args)
        fixed, per_step = fixed_and_per_step(run_of[key])
        vis = fixed_and_per_step(run_of[("tdqn-vis", "minilm")])[0] if shared_vis else 0.0
        cost = fixed - vis + GRID_STEPS * per_step
        total += cost
        phases = phases_after_vis(run_of[key])
        own_vis = {} if shared_vis else {phase: phases[phase] for phase in VIS_PHASES}
        for phase, seconds in own_vis.items():
            grid_phases[phase] += seconds
        grid_phases["other before 0"] += fixed - vis - sum(own_vis.values())
        for phase, share in step_shares(phases).items():
            grid_phases[phase] += GRID_STEPS * per_step * share
        print(f"   {method:<10} {critic:<12} fixed {fixed - vis:6.1f} s  per step "
              f"{1000 * per_step:5.2f} ms  -> {format_duration(cost)} a 20,000-step run",
              flush=True)
    runs = len(GRID) * GRID_SEEDS * GRID_TASKS
    grid_cpu = total * GRID_SEEDS * GRID_TASKS
    print(f"   {runs} runs: {grid_cpu / 3600:.1f} CPU hours; on {CORES} cores "
          f"{format_duration(grid_cpu / CORES)} (the goal: 5 hours)")
    print("   where the grid's CPU goes (VIS's phases as timed; the rest before step 0: start-up, "
          "VIS's critic, the first evaluation; the cost per step split as the runs' other phases)")
    for phase, seconds in grid_phases.items():
        print(f"     {phase:<15} {seconds * GRID_SEEDS * GRID_TASKS / 3600:5.1f} CPU h  "
              f"{100 * seconds / total:5.1f} %")


VIS_PHASES = ("vis_collection", "vis_updates")  # all before step 0
# the phases a run's cost per step is made of
STEP_PHASES = ("acting", "environment", "td_updates", "evaluation", "critic", "checkpoints")


def phases_after_vis(run: RunCost) -> dict[str, float]:
    """The run's phase split with the critic's time cut to its queries after step 0 (a run
    times its phases over the whole run, and VIS's queries come before step 0; the split
    assumes the same time a query)."""
    phases = dict(run.result["cpu_seconds"])
    first, last = (float(run.metrics[i].get("critic_queries") or 0) for i in (0, -1))
    if last > 0:
        phases["critic"] *= (last - first) / last
    return phases


def step_shares(phases: dict[str, float]) -> dict[str, float]:
    """Each of STEP_PHASES' share of their sum in a run's split (what no phase times, as the
    loop's own bookkeeping, is spread over them in proportion; an empty split: none)."""
    after = {phase: phases.get(phase, 0.0) for phase in STEP_PHASES}
    timed = sum(after.values())
    return {phase: seconds / timed for phase, seconds in after.items()} if timed else {}


class ReferenceEncoderNetwork(TDQNNetwork):
    """vias's heads on the original TDQN encoder: four GRUs over four parts of the text."""

    def __init__(self, vocab_size, n_templates, n_objects, embedding_dim=128, hidden_size=128,
                 **kwargs):
        kwargs.pop("goal_token", None)
        super().__init__(vocab_size, n_templates, n_objects, 128, 128, **kwargs)
        self.encoders = nn.ModuleList([nn.GRU(128, 128, batch_first=True) for _ in range(4)])
        self.hidden = nn.Linear(4 * 128, 128)
        self.marker_ids: list[int] | None = None

    def encode(self, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        parts = _split_at_markers(tokens, lengths, self.marker_ids or [])
        codes = []
        for gru, (part, part_lengths) in zip(self.encoders, parts, strict=True):
            out, _ = gru(self.embedding(part))
            codes.append(out[torch.arange(len(part)), part_lengths.clamp(min=1) - 1])
        return torch.cat(codes, 1)


def _split_at_markers(tokens, lengths, markers):
    """[B, T] -> four (tokens, lengths): goal, description, held, previous action."""
    width = tokens.shape[1]
    positions = torch.arange(width).unsqueeze(0)
    real = positions < lengths.unsqueeze(1)
    part = sum(torch.cumsum((tokens == m).long(), 1).clamp(max=1) for m in markers) \
        if markers else torch.zeros_like(tokens)
    out = []
    for k in range(4):
        mask = real & (part == k)
        counts = mask.sum(1)
        order = torch.argsort((~mask).to(torch.int8), dim=1, stable=True)
        gathered = torch.gather(tokens, 1, order)[:, : max(1, int(counts.max()))]
        keep = torch.arange(gathered.shape[1]).unsqueeze(0) < counts.unsqueeze(1)
        out.append((torch.where(keep, gathered, torch.zeros_like(gathered)), counts))
    return out


def cpu_seconds_of_tdqn(task: str, steps: int, reference: bool) -> float:
    from vias.train.config import RunConfig
    from vias.train.loop import Trainer

    config = RunConfig(task=task, method="tdqn", steps=steps, eval_every=1000,
                       checkpoint_every=steps)
    original = learner_module.TDQNNetwork
    if reference:
        learner_module.TDQNNetwork = ReferenceEncoderNetwork
    try:
        with tempfile.TemporaryDirectory() as out:
            trainer = Trainer(config, out, quiet=True)
            if reference:
                ids = trainer.tokenizer.ids
                for net in (trainer.learner.online, trainer.learner.target):
                    net.marker_ids = [ids[m] for m in MARKERS]
            start = time.process_time()
            trainer.run()
            return time.process_time() - start
    finally:
        learner_module.TDQNNetwork = original


def reference(args) -> None:
    print(f"3. whole TDQN runs of {args.reference_steps} steps, CPU seconds (one thread):")
    total = {False: 0.0, True: 0.0}
    for task in ("setup-table", "prepare-food", "turn-on-tv"):
        for is_reference in (False, True):
            seconds = cpu_seconds_of_tdqn(task, args.reference_steps, is_reference)
            total[is_reference] += seconds
            name = "reference TDQN encoder" if is_reference else "vias"
            print(f"   {task:<13} {name:<23} {seconds:7.1f} s  "
                  f"({args.reference_steps / seconds:.0f} steps/s)", flush=True)
    print(f"   whole-run ratio, reference / vias: x{total[True] / total[False]:.2f} (goal: x5)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="8fec61a", help="the commit to compare with")
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--method", default="tdqn-vias")
    parser.add_argument("--critic", default="oracle:0.05")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--grid-steps", type=int, default=2000)
    parser.add_argument("--reference-steps", type=int, default=2000)
    parser.add_argument("--parallel", action="store_true",
                        help="part 1: run this code and the baseline at once, one per core")
    parser.add_argument("--this-args", default="",
                        help="part 1: more `vias train` options for this code's run alone")
    parser.add_argument("--skip-headline", action="store_true", help="no part 1")
    parser.add_argument("--skip-baseline", action="store_true", help="part 1 without 8fec61a")
    parser.add_argument("--skip-grid", action="store_true")
    parser.add_argument("--skip-reference", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"torch {torch.__version__}; load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="vias-grid-speed-") as folder:
        root = Path(folder)
        if not args.skip_headline:
            headline(args, root)
        if not args.skip_grid:
            grid(args, root)
    if not args.skip_reference:
        reference(args)


if __name__ == "__main__":
    main()
