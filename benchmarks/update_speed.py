"""One VIS update, one TD update and one action choice on a task's own observations, on this
code and on the code of another commit, in CPU milliseconds.

    python benchmarks/update_speed.py [--baseline 4b69bb0] [--task prepare-food]
                                      [--repeats 60] [--profile [--width N] | --floor]

Data (the same on both codes, from one seed): 6,000 steps of a uniform-random agent on the
task's train split (paper protocol); D_init holds its first 1,500 distinct observations
with random values (the values do not change the cost), the replay every transition. Each
code runs in its own process, one after the other, with every observation's mention codes
computed before timing (a run computes them once per observation). Timed, as the mean of
``--repeats`` after 5 warm-up calls:
  VIS update    ``pretrain_step`` on 64 (and 256) observations of D_init (Eq. 3)
  TD update     ``update`` on 64 transitions with 16 observations of D_init, the target
                network run on every o' (cache off) and with the target cache on; and at
                today's batch of 32, as TDQN (no critic) and as TDQN+VIAS (16 of D_init;
                the critic's values on every 3rd step: Prepare Food asks every 2 to 4)
  acting        ``q_values`` of 1 state (the walk's observations in their order, as a run
                acts: each shares a prefix with the one before) and of 10 states

With ``--floor``, this code alone, each call at the model's sizes and at hidden and embedding
size 4 (the same calls over products a thousand times smaller): what is not arithmetic.
With ``--profile``, this code alone: where a TD update's time goes, from cProfile over
``--repeats`` updates (the profiler's own cost inflates calls with many small parts; read
the shares): the trie GRU's forward and backward, the rest of the backward, the target
network (its cache misses), the heads and the per-action scorer; ``--width 4`` with it:
where the calls' fixed cost goes.
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def measure(task: str, repeats: int, profile: bool = False, width: int | None = None) -> None:
    import numpy as np
    import torch

    from vias.agent import Tokenizer, Transition, make_replay
    from vias.agent.replay.init_buffer import InitBuffer
    from vias.train.build import build_learner
    from vias.train.config import RunConfig

    torch.set_num_threads(1)
    config = RunConfig(task=task, method="tdqn-vias", critic="oracle:0.05")
    if width is not None:  # the same calls on products a thousand times smaller
        config.agent.hidden_size = config.agent.embedding_dim = width
    env = config.make_env("train")
    tokenizer = Tokenizer(env.vocabulary_words(), max_len=config.agent.max_tokens)
    learner = build_learner(config.agent, tokenizer, env, seed=0)
    rng = np.random.default_rng(0)
    replay, init, seen, every_obs = make_replay(config.agent), InitBuffer(), set(), []
    # as a run's replay: TDQN's (no critic) and VIAS's (the critic asked every 3rd step)
    unasked, sparse = make_replay(config.agent), make_replay(config.agent)
    observation, info = env.reset(seed=0)
    for _ in range(6000):
        admissible = info["admissible_ids"]
        action = int(rng.integers(len(admissible)))
        tokens = tokenizer.encode(observation)
        every_obs.append(tokens)
        if observation not in seen and len(seen) < 1500:
            seen.add(observation)
            init.add(tokens, admissible, rng.random(len(admissible)))
        following, reward, terminated, truncated, next_info = env.step(info["admissible"][action])
        step = dict(obs=tokens, action=tuple(admissible[action]), reward=reward,
                    next_obs=tokenizer.encode(following), terminated=terminated,
                    next_admissible=next_info["admissible_ids"], admissible=admissible)
        asked = dict(f=float(rng.random()), f_admissible=rng.random(len(admissible)))
        replay.add(Transition(**step, **asked))
        unasked.add(Transition(**step))
        sparse.add(Transition(**step, **(asked if len(every_obs) % 3 == 0 else {})))
        if terminated or truncated:
            following, next_info = env.reset()
        observation, info = following, next_info
    for tokens in every_obs:
        learner.online.mentions.observation_codes(tokens)

    def ms(call, n=repeats):
        for _ in range(5):
            call()
        start = time.process_time()
        for _ in range(n):
            call()
        return 1000 * (time.process_time() - start) / n

    def td_update():
        batch = replay.sample(64, sample_rng)
        stats = learner.update(batch, init.sample(16, sample_rng), 1.0)
        replay.update_priorities(batch.indices, stats.pop("td_errors"))

    def td_update_at(buffer, size, with_init):
        def call():
            batch = buffer.sample(size, sample_rng)
            stats = learner.update(batch, init.sample(16, sample_rng) if with_init else None)
            buffer.update_priorities(batch.indices, stats.pop("td_errors"))
        return call

    sample_rng = np.random.default_rng(1)
    if profile:
        profile_td_update(td_update, repeats)
        return
    rows = {}
    for size in (64, 256):
        rows[f"VIS update, batch {size}"] = ms(
            lambda size=size: learner.pretrain_step(init.sample(size, sample_rng)))
    cache = learner.config.target_cache_size
    learner.config.target_cache_size = 0
    rows["TD update, 64 + 16 D_init, target on every o'"] = ms(td_update)
    learner.config.target_cache_size = cache
    rows["TD update, 64 + 16 D_init, target cache on"] = ms(td_update)
    rows["TD update, 32, no critic (TDQN)"] = ms(td_update_at(unasked, 32, False))
    rows["TD update, 32 + 16 D_init, f every 3rd step"] = ms(td_update_at(sparse, 32, True))
    states = [tokenizer.encode(o) for o in sorted(seen)[:10]]
    actions = [np.array([[0, 0, 0]])] * 10
    walk = itertools.cycle(every_obs)
    rows["acting, 1 state"] = ms(lambda: learner.q_values([next(walk)], actions[:1]),
                                 5 * repeats)
    rows["acting, 10 states"] = ms(lambda: learner.q_values(states, actions), 5 * repeats)
    import vias

    print(f"source\t{vias.__file__}")
    for name, value in rows.items():
        print(f"{name}\t{value:.2f}")


# (label, file suffix, function) of the parts of a TD update that the profile prints
PROFILED_PARTS = (
    ("the whole update", "agent/learner.py", "update"),
    ("trie GRU forward", "agent/gru.py", "forward"),
    ("trie GRU backward", "agent/gru.py", "backward"),
    ("backward, all of it", "autograd/__init__.py", "backward"),
    ("target network", "agent/learner.py", "_target_heads"),
    ("heads and scorer", "agent/network.py", "head_values"),
    ("Adam", "optim/adam.py", "step"),
)


def profile_td_update(td_update, repeats: int) -> None:
    import cProfile
    import pstats

    for _ in range(5):
        td_update()
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(repeats):
        td_update()
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    print(f"a TD update (64 + 16 D_init), profiled over {repeats}: CPU ms an update")
    for label, suffix, name in PROFILED_PARTS:
        cumulative = sum(entry[3] for (path, _, function), entry in stats.items()
                         if path.endswith(suffix) and function == name)
        print(f"   {label:<22} {1000 * cumulative / repeats:7.2f}")


def run_child(src: Path, extra: list[str]) -> dict[str, float]:
    """The figures of ``measure`` in a fresh process running the vias in ``src``."""
    src = Path(src).resolve()
    child = subprocess.run([sys.executable, __file__, "--child", *extra],
                           env={**os.environ, "PYTHONPATH": str(src)},
                           capture_output=True, text=True, check=True)
    rows = dict(line.split("\t") for line in child.stdout.splitlines())
    source = Path(rows.pop("source")).resolve()
    if not source.is_relative_to(src):  # an installed vias would measure the wrong code
        raise SystemExit(f"the child imported vias from {source}, not from {src}")
    return {row: float(value) for row, value in rows.items()}


def print_floor(task: str, repeats: int) -> None:
    """Each call at the model's hidden and embedding sizes and at 4: the same torch calls
    over products a thousand times smaller, so the second column is what the calls cost
    whatever their arithmetic (Python, the dispatcher, small tensors), and its share is what
    faster products could never remove."""
    print(f"{task}, CPU ms of one call (mean of {repeats}), this code; load average "
          f"{os.getloadavg()[0]:.1f}")
    src = Path(__file__).resolve().parents[1] / "src"
    figures = {width: run_child(src, ["--task", task, "--repeats", str(repeats)]
                                + ([] if width is None else ["--width", str(width)]))
               for width in (None, 4)}
    print(f"   {'':<48} {'model':>10} {'width 4':>10} {'floor':>7}")
    for row, full in figures[None].items():
        floor = figures[4][row]
        print(f"   {row:<48} {full:10.2f} {floor:10.2f} {floor / full:6.0%}")
    print(f"   load average at the end {os.getloadavg()[0]:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="4b69bb0")
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--repeats", type=int, default=60)
    parser.add_argument("--profile", action="store_true",
                        help="this code only: where a TD update's time goes (cProfile)")
    parser.add_argument("--rounds", type=int, default=1,
                        help="measure the two codes in turn this many times, keep each fastest")
    parser.add_argument("--floor", action="store_true",
                        help="this code only: each call at the model's width and at width 4")
    parser.add_argument("--width", type=int, default=None,
                        help="hidden and embedding size of the child's network (default: the "
                             "model's); with --profile, where the fixed cost goes")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child or args.profile:
        measure(args.task, args.repeats, profile=args.profile, width=args.width)
        return
    if args.floor:
        print_floor(args.task, args.repeats)
        return
    from grid_speed import ROOT, export_commit

    print(f"{args.task}, CPU ms of one call (mean of {args.repeats}, the fastest of "
          f"{args.rounds} rounds, the codes in turn); load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="vias-update-speed-") as folder:
        codes = {"this code": ROOT / "src",
                 args.baseline: export_commit(args.baseline, Path(folder))}
        figures: dict[str, dict[str, float]] = {}
        for _ in range(args.rounds):  # the codes in turn; each call's fastest round is kept
            for name, src in codes.items():
                rows = run_child(src, ["--task", args.task, "--repeats", str(args.repeats)])
                figures[name] = {row: min(value, figures.get(name, {}).get(row, value))
                                 for row, value in rows.items()}
    print(f"   {'':<48} {'this code':>10} {args.baseline:>10} {'ratio':>7}")
    for row, ours in figures["this code"].items():
        theirs = figures[args.baseline][row]
        print(f"   {row:<48} {ours:10.2f} {theirs:10.2f} x{theirs / ours:6.2f}")
    print(f"   load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
