"""The mention bits of one new observation: this code against another commit's, in CPU ms,
and whether both give the same bytes.

    python benchmarks/studies/mention_speed.py [--baseline f38650a] [--steps 4000]

Observations: the distinct ones of a uniform-random walk of ``--steps`` steps (seed 1) on
every task under both protocols, words as tokens as the agent reads them. Each code's
``MentionIndex._compute_codes`` (the work done once per distinct observation) runs on all of
them, in this process: the baseline's module is loaded from ``git archive`` of the commit
and given the same object names, number words and markers.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vias.agent import Tokenizer
from vias.train.build import build_learner
from vias.train.config import RunConfig


def walk_observations(config: RunConfig, tokenizer: Tokenizer, steps: int) -> list[np.ndarray]:
    env = config.make_env("train")
    rng = np.random.default_rng(1)
    seen: dict[str, np.ndarray] = {}
    observation, info = env.reset(seed=1)
    for _ in range(steps):
        seen.setdefault(observation, np.asarray(tokenizer.encode(observation)))
        action = info["admissible"][int(rng.integers(len(info["admissible"])))]
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            observation, info = env.reset()
    return list(seen.values())


def ms_each(compute, observations) -> tuple[float, list[np.ndarray]]:
    start = time.process_time()
    codes = [compute(tokens) for tokens in observations]
    return 1000 * (time.process_time() - start) / len(observations), codes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="f38650a")
    parser.add_argument("--steps", type=int, default=4000)
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the maintained scripts
    from grid_speed import export_commit

    with tempfile.TemporaryDirectory(prefix="vias-mention-speed-") as folder:
        path = export_commit(args.baseline, Path(folder)) / "vias" / "agent" / "mentions.py"
        spec = importlib.util.spec_from_file_location("baseline_mentions", path)
        baseline = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(baseline)
    print(f"CPU ms per distinct observation; this code against {args.baseline}")
    print(f"   {'task':<14} {'protocol':<9} {'observations':>12} {'this code':>10} "
          f"{args.baseline:>10} {'ratio':>7}  same bytes")
    for task in ("setup-table", "prepare-food", "turn-on-tv"):
        for protocol in ("paper", "heldout"):
            config = RunConfig(task=task, protocol=protocol)
            env = config.make_env("train")
            tokenizer = Tokenizer(env.vocabulary_words(), max_len=config.agent.max_tokens)
            ours = build_learner(config.agent, tokenizer, env, seed=0).online.mentions
            theirs = baseline.MentionIndex(ours.name_tokens, ours.number_tokens.tolist(),
                                           ours.marker_tokens)
            observations = walk_observations(config, tokenizer, args.steps)
            new_ms, new_codes = ms_each(ours._compute_codes, observations)
            old_ms, old_codes = ms_each(theirs._compute_codes, observations)
            same = all(a.dtype == b.dtype and np.array_equal(a, b)
                       for a, b in zip(new_codes, old_codes, strict=True))
            print(f"   {task:<14} {protocol:<9} {len(observations):>12,} {new_ms:10.3f} "
                  f"{old_ms:10.3f} x{old_ms / new_ms:6.1f}  {'yes' if same else 'NO'}")


if __name__ == "__main__":
    main()
