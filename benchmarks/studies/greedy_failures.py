"""Why does a trained policy fail a test episode? Cycles of the greedy policy, and what holds them.

    python benchmarks/studies/greedy_failures.py RUN_FOLDER [RUN_FOLDER ...] [--episodes 30]

For every run folder with a checkpoint (a ``vias train`` or ``vias sweep`` run), the greedy
policy of the checkpoint plays the run's evaluation instances (instance seeds 0, 1, ...), as
the run's evaluation does. Printed per run:

- the failures, and how many of them end in a *cycle* (the last 12 actions repeat with a
  period of 1 to 4);
- *excess*: along the cycles, the mean of the chosen pair's value over its own one-step
  backup, ``Q(o, a) - (r + gamma max_a' Q(o', a'))``, and the same over the steps of the
  successful episodes as the reference. A cycle earns no reward, so TD alone pulls its
  values down by gamma per turn until an action that leaves it is worth more: a clearly
  positive excess says TD has not corrected them;
- *coverage*: the share of the cycles' distinct (o, a) pairs that are in the run's replay
  buffer, and of their observations in D_init (what VIS pre-trained on). Pairs TD never saw
  are the network's extrapolation; pairs in D_init are held by Eq. 3 during training;
- *anchor*: over the cycle pairs in D_init, the mean of Q minus the D_init target the
  training pulls them to (``prior + trust (f - prior)``, f the critic's answer), beside
  Q minus the backup: a value that sits on the critic's target and above its backup is held
  by the critic's term, not by TD.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field

import numpy as np

from vias.experiments.policy import LoadedPolicy
from vias.train.folder import RunFolder

CYCLE_TAIL = 12


@dataclass
class Step:
    key: bytes  # the observation's tokens
    ids: tuple[int, int, int]
    q: float
    backup: float = 0.0


@dataclass
class Tally:
    failures: int = 0
    cycles: dict[int, int] = field(default_factory=dict)
    cycle_steps: list[Step] = field(default_factory=list)
    success_steps: list[Step] = field(default_factory=list)


def cycle_period(actions: list[str], tail: int = CYCLE_TAIL) -> int | None:
    """The smallest period 1..4 with which the last ``tail`` actions repeat, else None."""
    last = actions[-tail:]
    if len(last) < tail:
        return None
    for period in range(1, 5):
        if all(last[i] == last[i - period] for i in range(period, len(last))):
            return period
    return None


def tokens_key(tokens) -> bytes:
    return np.asarray(tokens, dtype=np.int64).tobytes()


def play(policy: LoadedPolicy, seed: int, gamma: float) -> tuple[bool, list[str], list[Step]]:
    """(success, actions, the steps with each chosen pair's one-step backup)."""
    env = policy.env
    observation, info = env.reset(options={"instance_seed": seed})
    actions, steps, rewards = [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        decision = policy.decide(observation, info["admissible"], info["admissible_ids"])
        if steps:
            steps[-1].backup = rewards[-1] + gamma * float(decision.values.max())
        steps.append(Step(tokens_key(policy.tokenizer.encode(observation)), decision.ids,
                          decision.q))
        observation, reward, terminated, truncated, info = env.step(decision.action)
        actions.append(decision.action)
        rewards.append(float(reward))
    last = 0.0 if terminated else float(policy.decide(
        observation, info["admissible"], info["admissible_ids"]).values.max())
    steps[-1].backup = rewards[-1] + gamma * last
    return bool(info["success"]), actions, steps


def tally_run(policy: LoadedPolicy, episodes: int) -> Tally:
    tally = Tally()
    for seed in range(episodes):
        success, actions, steps = play(policy, seed, policy.config.agent.gamma)
        if success:
            tally.success_steps.extend(steps)
            continue
        tally.failures += 1
        period = cycle_period(actions) or 0
        tally.cycles[period] = tally.cycles.get(period, 0) + 1
        if period:
            tally.cycle_steps.extend(steps[-CYCLE_TAIL:])
    return tally


def training_data(folder: str) -> tuple[set, dict]:
    """(the replay buffer's (o, a) pairs, D_init's (o, a) -> the target Eq. 3 pulls Q to)."""
    saved = RunFolder(folder).load_checkpoint()
    replay = {(tokens_key(item["obs"]), tuple(int(x) for x in item["action"]))
              for item in (saved.get("replay") or {}).get("items", [])}
    targets = {}
    init = saved.get("init_buffer")
    if init:
        for obs, actions, values in zip(init["obs"], init["actions"], init["values"],
                                        strict=True):
            key = tokens_key(obs)
            for ids, value in zip(actions, values, strict=True):
                shrunk = init["prior"] + init["trust"] * (float(value) - init["prior"])
                targets[(key, tuple(int(x) for x in ids))] = shrunk
    return replay, targets


def excess(steps: list[Step]) -> str:
    return f"{np.mean([s.q - s.backup for s in steps]):+.3f}" if steps else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="run folders with a checkpoint")
    parser.add_argument("--episodes", type=int, default=30)
    args = parser.parse_args()
    print("| run | step | failures | in a cycle (period: count) | excess: cycle / success | "
          "cycle pairs in replay | in D_init | anchor: Q - target / Q - backup |")
    print("|---|---|---|---|---|---|---|---|")
    for folder in args.folders:
        policy = LoadedPolicy.from_run(folder)
        tally = tally_run(policy, args.episodes)
        replay, targets = training_data(folder)
        in_cycle = sum(count for period, count in tally.cycles.items() if period)
        periods = ", ".join(f"{p}: {c}" for p, c in sorted(tally.cycles.items()) if p)
        pairs = {(s.key, s.ids): s for s in tally.cycle_steps}
        in_replay = np.mean([pair in replay for pair in pairs]) if pairs else float("nan")
        held = [s for pair, s in pairs.items() if pair in targets]
        in_init = len(held) / len(pairs) if pairs else float("nan")
        anchor = (f"{np.mean([s.q - targets[(s.key, s.ids)] for s in held]):+.3f} / "
                  f"{excess(held)}") if held else "-"
        print(f"| {folder} | {policy.step} | {tally.failures} / {args.episodes} | "
              f"{in_cycle} ({periods or '-'}) | {excess(tally.cycle_steps)} / "
              f"{excess(tally.success_steps)} | {in_replay:.2f} | {in_init:.2f} | {anchor} |")


if __name__ == "__main__":
    main()
