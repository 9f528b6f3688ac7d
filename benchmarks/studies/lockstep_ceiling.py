"""The most that stepping R runs in lockstep could save on a TD update, a VIS update and acting.

    python benchmarks/studies/lockstep_ceiling.py [--task prepare-food] [--runs 1,5,10] [--batch 32]
                                          [--vis-batch 64] [--repeats 30] [--rounds 3]
                                          [--warm 200]

At today's batch half of a TD update and all of acting is the fixed cost of torch calls
(``update_speed.py --floor``), the same for one row as for many, so ten seeds of a grid cell
that took their steps together, each call carrying every seed's tensors, would pay it once.
``lockstep_gru.py`` measures a real lockstep loop on the GRU's forward alone. This bounds the
whole of each call from above, without writing a lockstep trainer: R runs' batches are one
batch of one network whose vocabulary is R copies of the task's (run r's words moved into
the r-th copy; the padding and the part markers kept, so the goal GRU reads what it reads
alone). No prefix is then shared across runs, each run's share of a batch is its own batch
of ``--batch``, and every call does the work of all R at once. Left out, so a real lockstep
trainer would save less: its products would be batched over R sets of weights (``bmm``,
slower per multiply-add than one ``mm``: ``lockstep_gru.py``), each depth padded to the
widest run, Adam and the gradient clipping over R sets of parameters, and the priorities,
the target caches and the episodes of R runs kept apart.

Data (seed 0): ``--walk`` steps of a uniform-random agent on the task's train split; run
r's replay and D_init are those steps with run r's words, each pooled into one replay and
one D_init. Both networks first take ``--warm`` TD updates untimed (a TD update's cost
depends on how full the target cache is, and a sync every 500 updates empties it). Timed,
as the mean CPU ms of ``--repeats`` calls after 5 warm-up calls, for R runs one after the
other (R calls of one run's network) and in one call (the pooled one), the two in turn
``--rounds`` times, each the fastest of its rounds (one run's: of all rounds so far, the
first row's with ``--runs`` starting at 1):
  TD update   TDQN's (no critic), ``--batch`` transitions a run, the target cache on
  VIS update  ``pretrain_step`` on ``--vis-batch`` observations of D_init a run
  acting      ``q_values`` of one state a run: one after the other, each run resumes from
              the prefix its state shares with its last (as a run acts); in one call, R
              states without that resume (``nn.GRU`` over the padded batch)
  acting, tails  the same, in one call R states' tails alone (what follows the prefix each
              shares with its run's state before): the cost of a lockstep that resumed
              every run at once (its goal GRU would read less: the tail holds no goal)
"""

from __future__ import annotations

import argparse
import itertools
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
import torch

from vias.agent import TDQNLearner, Tokenizer, Transition, make_replay
from vias.agent.mentions import MARKERS, MentionIndex
from vias.agent.prefix_states import _common_prefix
from vias.agent.replay.init_buffer import InitBuffer
from vias.train.config import RunConfig


def kept_ids(tokenizer: Tokenizer) -> np.ndarray:
    """The ids no run moves: the padding and the words that open the observation's parts."""
    return np.array([0, *(tokenizer.ids[word] for word in MARKERS)], dtype=np.int64)


def run_tokens(tokens: np.ndarray, run: int, vocab_size: int, kept: np.ndarray) -> np.ndarray:
    """Run ``run``'s copy of a token sequence: every id but the kept ones moved by
    ``run * vocab_size``, so the copies of two runs share no prefix past a kept id."""
    tokens = np.asarray(tokens, dtype=np.int64)
    return np.where(np.isin(tokens, kept), tokens, tokens + run * vocab_size)


@dataclass
class Walk:
    """A random walk's transitions (the fields of ``Transition``) and its distinct states."""

    steps: list[dict]
    distinct: list[tuple[np.ndarray, np.ndarray]]  # D_init's observations and their actions


def random_walk(config: RunConfig, tokenizer: Tokenizer, n_steps: int) -> Walk:
    env = config.make_env("train")
    rng = np.random.default_rng(0)
    walk, seen = Walk([], []), set()
    observation, info = env.reset(seed=0)
    for _ in range(n_steps):
        admissible = info["admissible_ids"]
        choice = int(rng.integers(len(admissible)))
        tokens = tokenizer.encode(observation)
        if observation not in seen:
            seen.add(observation)
            walk.distinct.append((tokens, admissible))
        following, reward, terminated, truncated, next_info = env.step(info["admissible"][choice])
        walk.steps.append(dict(obs=tokens, action=tuple(admissible[choice]), reward=reward,
                               next_obs=tokenizer.encode(following), terminated=terminated,
                               next_admissible=next_info["admissible_ids"],
                               admissible=admissible))
        if terminated or truncated:
            following, next_info = env.reset()
        observation, info = following, next_info
    return walk


class Pooled:
    """R runs as one network over R copies of the vocabulary, one replay and one D_init."""

    def __init__(self, config: RunConfig, tokenizer: Tokenizer, walk: Walk, runs: int):
        env = config.make_env("train")
        agent = config.agent
        agent.buffer_size = max(agent.buffer_size, runs * len(walk.steps))
        agent.target_cache_size *= runs  # each run's cache, side by side
        vocab, kept = tokenizer.vocab_size, kept_ids(tokenizer)
        self.learner = TDQNLearner(
            agent, vocab_size=runs * vocab, n_templates=len(env.templates),
            n_objects=len(env.object_vocabulary), template_arity=env.template_arity, seed=0,
            goal_token=tokenizer.ids["obs"],
            mentions=MentionIndex.from_names(tokenizer, env.object_vocabulary.names))
        self.replay, self.init = make_replay(agent), InitBuffer()
        rng = np.random.default_rng(1)
        self.states = []  # each run's walk of observations, for acting
        for run in range(runs):
            def moved(tokens, run=run):
                return run_tokens(tokens, run, vocab, kept)
            for step in walk.steps:
                self.replay.add(Transition(**{**step, "obs": moved(step["obs"]),
                                              "next_obs": moved(step["next_obs"])}))
            for tokens, admissible in walk.distinct[:1500]:
                self.init.add(moved(tokens), admissible, rng.random(len(admissible)))
            self.states.append([(moved(step["obs"]), step["admissible"]) for step in walk.steps])
        # each state's tail after the prefix it shares with the state before (at least a token)
        self.tails = [[states[0][0]] + [
            now[min(_common_prefix(before, now), len(now) - 1):]
            for (before, _), (now, _) in itertools.pairwise(states)]
            for states in self.states]
        for states in self.states:  # a run computes each observation's codes once
            for tokens, _ in states:
                self.learner.online.mentions.observation_codes(tokens)
        self.runs, self.sample_rng, self.position = runs, np.random.default_rng(2), 0

    def td_update(self, batch: int) -> None:
        sample = self.replay.sample(self.runs * batch, self.sample_rng)
        stats = self.learner.update(sample)
        self.replay.update_priorities(sample.indices, stats.pop("td_errors"))

    def vis_update(self, batch: int) -> None:
        self.learner.pretrain_step(self.init.sample(self.runs * batch, self.sample_rng))

    def act_each(self) -> None:
        """One state of run 0's walk (the single-run network resumes from the last)."""
        tokens, admissible = self.states[0][self.position % len(self.states[0])]
        self.learner.q_values([tokens], [admissible])
        self.position += 1

    def act_together(self, tails: bool = False) -> None:
        """One state of every run's walk in one call (``tails``: of each, only what follows
        the prefix it shares with the run's state before)."""
        at = self.position % len(self.states[0])
        tokens = [(run_tails if tails else [t for t, _ in states])[at]
                  for states, run_tails in zip(self.states, self.tails, strict=True)]
        self.learner.q_values(tokens, [states[at][1] for states in self.states])
        self.position += 1


def mean_ms(call, repeats: int) -> float:
    for _ in range(5):
        call()
    start = time.process_time()
    for _ in range(repeats):
        call()
    return 1000 * (time.process_time() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--runs", default="1,5,10")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--vis-batch", type=int, default=64)
    parser.add_argument("--walk", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--warm", type=int, default=200,
                        help="TD updates of each network before timing (a target sync: 500)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = RunConfig(task=args.task, method="tdqn", critic="none")
    tokenizer = Tokenizer(config.make_env("train").vocabulary_words(),
                          max_len=config.agent.max_tokens)
    walk = random_walk(config, tokenizer, args.walk)
    print(f"{args.task}: CPU ms a run of one call, R runs one after the other against R in one "
          f"call (an upper bound of lockstep; TD batch {args.batch}, VIS batch {args.vis_batch};"
          f" the two in turn, the fastest of {args.rounds} rounds each)")
    names = ("TD update", "VIS update", "acting", "acting, tails")
    print(f"   {'runs':>4}  " + "  ".join(f"{name:>26}" for name in names))
    # one run's figure: its fastest over every round so far (beside a large pooled network's
    # calls its own run slower, their data pushing its own out of the CPU's caches)
    best_each = dict.fromkeys(names, np.inf)
    for runs in (int(r) for r in args.runs.split(",")):
        one, pooled = (Pooled(RunConfig(task=args.task, method="tdqn", critic="none"),
                              tokenizer, walk, r) for r in (1, runs))
        for _ in range(args.warm):  # both as far into a target period, their caches as full
            one.td_update(args.batch)
            pooled.td_update(args.batch)
        each, together = timed_calls(one, args, False), timed_calls(pooled, args, True)
        best_together = dict.fromkeys(names, np.inf)
        for _ in range(args.rounds):  # in turn: a change of the machine's load hits both
            for name in names:
                (call, times), (call_all, _) = each[name], together[name]
                best_each[name] = min(best_each[name], mean_ms(call, times * args.repeats))
                best_together[name] = min(best_together[name],
                                          mean_ms(call_all, times * args.repeats) / runs)
        cells = (f"{best_each[name]:6.2f} -> {best_together[name]:6.2f}  "
                 f"x{best_each[name] / best_together[name]:5.2f}" for name in names)
        print(f"   {runs:4d}  " + "  ".join(cell.rjust(26) for cell in cells), flush=True)


def timed_calls(pooled: Pooled, args, lockstep: bool) -> dict[str, tuple]:
    """Each timed row's call and how many times ``--repeats`` it runs."""
    return {"TD update": (partial(pooled.td_update, args.batch), 1),
            "VIS update": (partial(pooled.vis_update, args.vis_batch), 1),
            "acting": (pooled.act_together if lockstep else pooled.act_each, 5),
            "acting, tails": (partial(pooled.act_together, tails=True) if lockstep
                              else pooled.act_each, 5)}


if __name__ == "__main__":
    main()
