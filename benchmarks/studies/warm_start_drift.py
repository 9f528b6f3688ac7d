"""Why a correct warm start was lost: the experiment that tells the causes apart.

    python benchmarks/studies/warm_start_drift.py [--task prepare-food] [--steps 3000] [--seed 0]
                                          [--variants td,exact-taken,...] [--workers 2]

TDQN+VIS with the exact planner critic (``oracle``), the learner of the paper's exact
form (D_init left out of the loss, VAS on the taken action, one VIS collection, the
optimizer kept from pre-training, no mention bits), trained with one change per variant:

- ``td``: as it is: TD on the replay (target network, Huber per head);
- ``exact-taken``: the TD target replaced by the exact Q*(o, a) of the stored action (no
  bootstrap, no target network: if the targets were the cause, this would keep the start);
- ``exact-all``: exact Q* for every admissible action of each replayed observation;
- ``init``: TD, plus Eq. 3 on D_init kept in the loss (weight 4, 16 observations);
- ``fresh``: TD, with a fresh Adam after VIS;
- ``init+fresh``: both.

Every 500 steps: greedy success on the 10 test instances, and probes of the network on
(a) every state along the optimal plans of those instances (top-1: its best action is an
optimal one; err*: mean Q - Q* of the optimal actions, signed) and (b) up to 300 states the
training policy has visited (MAE of Q against Q* over all their actions).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
import tempfile

import numpy as np

VARIANTS = ("td", "exact-taken", "exact-all", "init", "fresh", "init+fresh")
GAMMA = 0.9


def _paper_form(config):
    agent, shaping = config.agent, config.shaping
    agent.init_weight, agent.vas_actions, agent.fresh_optimizer = 0.0, "taken", False
    agent.mentions = False
    shaping.vis_rounds = 1
    return config


def run_variant(task: str, variant: str, steps: int, seed: int) -> list[dict]:
    import torch

    from vias.agent.network import action_values
    from vias.home.env import HouseholdEnv
    from vias.home.planner import plan, q_star
    from vias.train.config import RunConfig
    from vias.train.loop import Trainer

    config = _paper_form(RunConfig(task=task, method="tdqn-vis", critic="oracle", steps=steps,
                                   eval_every=500, seed=seed, checkpoint_every=10**9,
                                   protocol="heldout"))
    if variant in ("init", "init+fresh"):
        config.agent.init_weight = 4.0
    if variant in ("fresh", "init+fresh"):
        config.agent.fresh_optimizer = True

    def qstar(env):
        return np.asarray(q_star(env.instance, env.state, list(env.admissible), GAMMA))

    class Probed(Trainer):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.visited = {}  # observation tokens -> (admissible ids, Q*)
            self.pair_q = {}  # (observation tokens, action) -> Q*
            self.log = []
            env, self.path_states = HouseholdEnv(task, "test"), []
            for k in range(config.eval_episodes):
                observation, _ = env.reset(options={"instance_seed": k})
                for action in plan(env.instance, env.state):
                    self.path_states.append((self.tokenizer.encode(observation),
                                             env.admissible_ids.copy(), qstar(env)))
                    text = env.admissible_texts[env.admissible.index(action)]
                    observation, *_ = env.step(text)

        def _env_step(self):
            tokens = self.tokenizer.encode(self.observation)
            here = (self.env.admissible_ids.copy(), qstar(self.env))
            self.visited.setdefault(tokens.tobytes(), here)
            super()._env_step()
            t = self.replay.storage.items[(self.replay.storage.pos - 1) % self.replay.capacity]
            row = int(np.flatnonzero((here[0] == np.array(t.action)).all(1))[0])
            self.pair_q[(t.obs.tobytes(), t.action)] = here[1][row]

        def _learn(self):
            if variant not in ("exact-taken", "exact-all"):
                return super()._learn()
            batch = self.replay.sample(self.config.agent.batch_size, self.replay_rng)
            learner = self.learner
            heads = learner.online(batch.obs_tokens, batch.obs_lengths)
            keys = [batch.obs_tokens[i, : int(batch.obs_lengths[i])].numpy().tobytes()
                    for i in range(len(batch.obs_tokens))]
            if variant == "exact-taken":
                target = [self.pair_q[(keys[int(batch.obs_index[j])],
                                       tuple(int(v) for v in batch.actions[j]))]
                          for j in range(len(batch))]
                q = action_values(heads, batch.obs_index, batch.actions, learner.arity)
                loss = (batch.weights * (q - torch.tensor(target, dtype=torch.float32)) ** 2)
            else:
                rows, actions, target = [], [], []
                for r, key in enumerate(keys):
                    ids, values = self.visited[key]
                    rows += [r] * len(ids)
                    actions.append(ids)
                    target.append(values)
                q = action_values(heads, torch.tensor(rows),
                                  torch.from_numpy(np.concatenate(actions)), learner.arity)
                loss = (q - torch.tensor(np.concatenate(target), dtype=torch.float32)) ** 2
            learner._step(loss.mean())
            learner.n_updates += 1
            self.replay.update_priorities(batch.indices, np.full(len(batch), 1e-3))

        def _probe(self, states):
            q_all = self.learner.q_values([s[0] for s in states], [s[1] for s in states])
            top1, err, mae = [], [], []
            for (_, _, q_star_values), q in zip(states, q_all, strict=True):
                best = q_star_values >= q_star_values.max() - 1e-9
                top1.append(bool(best[int(np.argmax(q))]))
                err.append(float(np.mean(q[best] - q_star_values[best])))
                mae.append(float(np.mean(np.abs(q - q_star_values))))
            return float(np.mean(top1)), float(np.mean(err)), float(np.mean(mae))

        def _evaluate(self):
            super()._evaluate()
            top1, err, _ = self._probe(self.path_states)
            visited = [(np.frombuffer(k, dtype=np.int64), *v)
                       for k, v in list(self.visited.items())[:300]]
            record = {"step": self.step, "success": self.rows[-1]["success_rate"],
                      "path_top1": top1, "path_err_best": err,
                      "visited_mae": self._probe(visited)[2] if visited else None}
            self.log.append(record)

    with tempfile.TemporaryDirectory() as out:
        trainer = Probed(config, out, quiet=True)
        trainer.run()
        return trainer.log


def _job(args):
    task, variant, steps, seed = args
    import torch

    torch.set_num_threads(1)
    return variant, run_variant(task, variant, steps, seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print the records as JSON")
    args = parser.parse_args()
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}: use {', '.join(VARIANTS)}")
    jobs = [(args.task, v, args.steps, args.seed) for v in variants]
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        results = dict(pool.map(_job, jobs))
    if args.json:
        json.dump(results, sys.stdout, indent=1)
        return
    print(f"{args.task}, TDQN+VIS with the exact oracle, seed {args.seed}: success / path "
          f"top-1 / path err* / visited MAE at each evaluation")
    for variant in variants:
        log = results[variant]
        print(f"{variant:<12} success  " + " ".join(f"{r['success']:.1f}" for r in log))
        print(f"{'':<12} top-1    " + " ".join(f"{r['path_top1']:.2f}" for r in log))
        print(f"{'':<12} err*     " + " ".join(f"{r['path_err_best']:+.3f}" for r in log))
        print(f"{'':<12} vis. MAE " + " ".join(
            "-" if r["visited_mae"] is None else f"{r['visited_mae']:.3f}" for r in log))


if __name__ == "__main__":
    main()
