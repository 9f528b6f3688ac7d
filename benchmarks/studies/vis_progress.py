"""When has VIS learned? The greedy policy measured along pre-training, update by update.

    python benchmarks/studies/vis_progress.py [--tasks all] [--seeds 0-2] [--critic oracle:0.05]
        [--every 100] [--episodes 30] [--protocol paper] [--workers 1] [-- TRAIN FLAGS]

For each task and seed, TDQN+VIS is pre-trained with the default settings (no training
step). Every ``--every`` updates of every round, without touching the run's random streams:

- *success*: the greedy policy of the online network on the run's own evaluation instances
  (the instances that step 0 of a run is measured on);
- *train*: the same policy on as many instances of the training split (under the held-out
  protocol, homes VIS collected in: a gap to *success* is the cost of unseen homes, not of
  the fit);
- *top-1*: the share of D_init's observations whose best action under the network is a best
  action under the critic's answers (what the fit has learned of the critic's ranking);
- *avg*: the greedy policy of a Polyak average of the online weights kept over all of
  VIS's updates (``--tau``; the run itself does not use it), on the evaluation instances:
  whether averaging the iterates steadies what the last iterate gives;
- *loss*: the Eq. 3 loss of the last update.

It tells which of two things VIS's updates buy: if success reaches its round's final value
long before the round ends, the updates past that point are arithmetic a stop rule can
save; if it keeps rising to the last update, the updates are needed and only the data of
the rounds can make VIS cheaper. The last point of each run equals its step 0 (checked and
printed).
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile

import numpy as np


def _top1(learner, buffer, chunk: int = 256) -> float:
    """Share of D_init's observations where argmax Q is among the critic's argmax."""
    hits = []
    for start in range(0, len(buffer), chunk):
        q = learner.q_values(buffer.obs[start:start + chunk], buffer.actions[start:start + chunk])
        for values, f in zip(q, buffer.values[start:start + chunk], strict=True):
            hits.append(f[int(np.argmax(values))] >= f.max() - 1e-9)
    return float(np.mean(hits))


def trace(task: str, seed: int, critic: str, every: int, episodes: int, protocol: str,
          tau: float, flags: list[str]) -> dict:
    import copy

    import torch

    import vias.train.loop as loop
    from vias.agent.policy import score_actions
    from vias.cli.options import add_dataclass_arguments, dataclass_from_args
    from vias.train.config import RunConfig
    from vias.train.evaluate import evaluate

    torch.set_num_threads(1)
    parser = argparse.ArgumentParser()
    add_dataclass_arguments(parser, RunConfig)
    config = dataclass_from_args(RunConfig, parser.parse_args([
        "--task", task, "--method", "tdqn-vis", "--critic", critic, "--seed", str(seed),
        "--steps", "0", "--eval-episodes", str(episodes), "--protocol", protocol, *flags]))
    config.validate()
    points: list[dict] = []
    rounds = {"index": 0, "offset": 0}
    averaged: dict = {}  # the Polyak average of the online weights, from VIS's first update
    original = loop.pretrain

    with tempfile.TemporaryDirectory() as out:
        trainer = loop.Trainer(config, out, quiet=True)

        def greedy_on(network):
            def choose(envs, observations, infos):
                tokens = [trainer.tokenizer.encode(o) for o in observations]
                q = score_actions(network, tokens, [info["admissible_ids"] for info in infos],
                                  trainer.learner.arity)
                return [int(np.argmax(values)) for values in q]
            return choose

        train_envs = [config.make_env("train") for _ in range(episodes)]

        def measure(update: int, loss: float) -> None:
            gamma, online = config.agent.gamma, trainer.learner.online
            result = evaluate(trainer.eval_envs, greedy_on(online), episodes, gamma)
            train = evaluate(train_envs, greedy_on(online), episodes, gamma)
            avg = evaluate(trainer.eval_envs, greedy_on(averaged["net"]), episodes, gamma)
            points.append({"round": rounds["index"], "update": rounds["offset"] + update + 1,
                           "success": result.success_rate, "train": train.success_rate,
                           "avg": avg.success_rate, "loss": loss,
                           "top1": _top1(trainer.learner, trainer.init_buffer)})

        def traced(learner, buffer, updates, batch, rng, on_update=None, **options):
            rounds["index"] += 1

            def hook(update: int, loss: float) -> None:
                net = averaged.get("net")
                averaged["steps"] = averaged.get("steps", 0) + 1
                if net is None:
                    averaged["net"] = copy.deepcopy(learner.online).requires_grad_(False)
                else:  # as --vis-averaging: the mean of the first 1 / tau, then Polyak
                    with torch.no_grad():
                        torch._foreach_lerp_(list(net.parameters()),
                                             list(learner.online.parameters()),
                                             max(tau, 1.0 / averaged["steps"]))
                if (update + 1) % every == 0 or update + 1 == updates:
                    measure(update, loss)

            summary = original(learner, buffer, updates, batch, rng, on_update=hook, **options)
            rounds["offset"] += int(summary["vis_updates_run"])
            return summary

        loop.pretrain = traced
        try:
            trainer.run()
        finally:
            loop.pretrain = original
        step0 = trainer.rows[0]["success_rate"]
    return {"task": task, "seed": seed, "points": points, "step0": step0}


def _job(args):
    return trace(*args)


def _first_at(points: list[dict], level: float) -> int:
    return next(p["update"] for p in points if p["success"] >= level)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--seeds", default="0-2")
    parser.add_argument("--critic", default="oracle:0.05")
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--protocol", default="paper", choices=["paper", "heldout"])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--tau", type=float, default=0.01,
                        help="the averaged weights move max(tau, 1 / n) of the way to the "
                        "online ones after the n-th update (as --vis-averaging)")
    parser.add_argument("flags", nargs="*", help="after --: more `vias train` flags")
    args = parser.parse_args()
    if args.every < 1:
        raise SystemExit(f"--every must be >= 1, got {args.every}")
    if not 0 < args.tau <= 1:
        raise SystemExit(f"--tau must be in (0, 1], got {args.tau}")
    from vias.experiments.grid import parse_seeds, parse_tasks

    jobs = [(t, s, args.critic, args.every, args.episodes, args.protocol, args.tau,
             args.flags)
            for t in parse_tasks(args.tasks) for s in parse_seeds(args.seeds)]
    print(f"VIS with {args.critic}, {args.protocol} protocol, greedy success on "
          f"{args.episodes} evaluation instances every {args.every} updates", flush=True)
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for run in pool.imap(_job, jobs):  # in order, each printed as soon as it is done
            report(run)


def report(run: dict) -> None:
    points = run["points"]
    final = points[-1]["success"]
    print(f"\n{run['task']} seed {run['seed']}: step 0 of the run {run['step0']:.2f}, "
          f"last point {final:.2f}")
    print("  round  update  success  train    avg  top-1     loss")
    for p in points:
        print(f"  {p['round']:>5}  {p['update']:>6}  {p['success']:>7.2f}  "
              f"{p['train']:>5.2f}  {p['avg']:>5.2f}  {p['top1']:>5.3f}  {p['loss']:.5f}")
    total = points[-1]["update"]
    print(f"  first at the final success: update {_first_at(points, final)} of {total}; "
          f"within 0.05 of it: update {_first_at(points, final - 0.05)}", flush=True)


if __name__ == "__main__":
    main()
