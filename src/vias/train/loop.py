"""One run of Algorithm 1: VIS pre-training, the training loop, evaluation, checkpoints.

    initialization (VIS):  D_init <- {(o, a, f)} from observations met before training;
                           minimise (f - Q(o, a))^2 (Eq. 3); sync the target network
    training:              act by softmax over Q among the admissible actions; every k steps
                           ask the critic for f; store (o, a, r, o', terminated, A(o'), f);
                           update Q on a prioritized mini-batch with TD + lambda (f - Q)^2
                           (Eq. 4, 5); RS adds eta * rating to r instead
    evaluation:            at step 0 and every ``eval_every`` steps, greedy episodes on the
                           held-out test instances (Section 5.3)

Everything a run needs to continue lives in its checkpoint (networks, optimizer, replay,
every random generator, the environment's state and counters), so a run killed at any
moment and resumed gives the same metrics as one that was never interrupted.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vias.agent import TDQNLearner, Tokenizer, Transition, make_policy, make_replay, torch_setup
from vias.agent.policy import linear_schedule
from vias.critics.base import rating_from_values
from vias.home.env import HouseholdEnv
from vias.methods import get_method
from vias.methods.rs import shaped_reward
from vias.methods.vas import query_interval
from vias.methods.vis import collect, collect_demos, critic_query, pretrain
from vias.train import checkpoint as ckpt
from vias.train.config import RunConfig
from vias.train.evaluate import evaluate
from vias.train.folder import RunFolder

RECENT_EPISODES = 100
TENSORBOARD_TAGS = {
    "eval/success_rate": "success_rate",
    "eval/mean_return": "mean_return",
    "eval/mean_length": "mean_length",
    "train/loss": "loss",
    "train/mean_q": "mean_q",
    "train/success_rate": "train_success_rate",
    "critic/queries": "critic_queries",
    "critic/failures": "critic_failures",
}


@dataclass
class RunResult:
    out: Path
    finished: bool
    resumed_from: int | None
    metrics: list[dict[str, Any]]
    critic_stats: dict[str, Any] | None


class Trainer:
    def __init__(self, config: RunConfig, out: str | Path, *, quiet: bool = False, critic=None):
        config.validate()
        self.config = config
        self.method = get_method(config.method)
        self.folder = RunFolder(out)
        self.quiet = quiet
        torch_setup(1)
        self.env = HouseholdEnv(config.task, "train", config.scene, config.max_episode_steps)
        self.eval_env = HouseholdEnv(config.task, "test", config.scene, config.max_episode_steps)
        agent = config.agent
        self.tokenizer = Tokenizer(self.env.vocabulary_words(), max_len=agent.max_tokens)
        self.learner = TDQNLearner(
            agent,
            vocab_size=self.tokenizer.vocab_size,
            n_templates=len(self.env.templates),
            n_objects=len(self.env.object_vocabulary),
            template_arity=self.env.template_arity,
            seed=config.seed,
            goal_token=self.tokenizer.ids.get("obs"),
        )
        self.replay = make_replay(agent)
        self.policy = make_policy(agent, seed=config.seed)
        self.greedy = make_policy(agent, greedy=True)
        self.replay_rng = np.random.default_rng([config.seed, 1])
        self.vis_rng = np.random.default_rng([config.seed, 2])
        self.critic = critic if critic is not None else self._make_critic()
        # counters and running figures, all saved in checkpoints
        self.step = 0
        self.episodes = 0
        self.recent_successes: deque[float] = deque(maxlen=RECENT_EPISODES)
        self.rows: list[dict[str, Any]] = []
        self.train_stats: list[dict[str, float]] = []
        self.vis_summary: dict[str, float] | None = None
        self.wall_offset = 0.0
        self.critic_stats_before: dict[str, Any] = {}

    # -- building --------------------------------------------------------------------------
    def _make_critic(self):
        if not self.method.uses_critic:
            return None
        from vias.critics.spec import make_critic

        critic = make_critic(
            self.config.critic,
            cache_path=self.config.critic_cache,
            offline=self.config.critic_offline,
            gamma=self.config.agent.gamma,
            seed=self.config.seed,
        )  # checks the critic: an unreachable server or a missing key fails here
        return critic

    # -- the run ---------------------------------------------------------------------------
    def run(self) -> RunResult:
        folder = self.folder
        folder.prepare(self.config)
        if folder.finished:
            self._say(f"{folder.path}: this run has finished; nothing to do")
            return RunResult(folder.path, True, None, folder.read_metrics(), None)
        resumed_from = self._resume() if folder.checkpoint_path.is_file() else None
        self.started = time.perf_counter() - self.wall_offset
        self.writer = _summary_writer(folder.events_path, purge_step=resumed_from)
        try:
            if resumed_from is None:
                self._initialize()
            self._train()
        finally:
            self.writer.close()
        critic_stats = self._critic_stats()
        folder.write_json(
            folder.result_path,
            {
                "steps": self.step,
                "episodes": self.episodes,
                "final": self.rows[-1],
                "critic": critic_stats,
                "critic_config": None if self.critic is None else self.critic.config(),
                "vis": self.vis_summary,
                "wall_time": time.perf_counter() - self.started,
            },
        )
        return RunResult(folder.path, True, resumed_from, self.rows, critic_stats)

    def _initialize(self) -> None:
        """Before the first step: VIS pre-training, the step-0 evaluation, the first episode."""
        if self.method.vis:
            self._pretrain_vis()
        self.observation, self.info = self.env.reset(seed=self.config.seed)
        self._begin_episode()
        self._evaluate()
        self._checkpoint()

    def _train(self) -> None:
        config = self.config
        total = config.steps if self.method.learns else 0
        with tqdm(
            total=total,
            initial=self.step,
            disable=self.quiet,
            unit="step",
            dynamic_ncols=True,
            desc=f"{config.method} {config.task}",
        ) as progress:
            self.progress = progress
            while self.step < total:
                self._env_step()
                self.step += 1
                progress.update(1)
                if self._should_learn():
                    self._learn()
                if self.step % config.eval_every == 0 or self.step == total:
                    self._evaluate()
                if self.step % config.checkpoint_every == 0 or self.step == total:
                    self._checkpoint()

    # -- acting ----------------------------------------------------------------------------
    def _begin_episode(self) -> None:
        self.episode_step = 0
        optimal = self.info["instance"]["optimal_length"]
        self.query_every = query_interval(
            optimal, self.config.shaping.query_every, self.config.shaping.query_fraction
        )

    def _env_step(self) -> None:
        env, agent = self.env, self.config.agent
        observation, info = self.observation, self.info
        tokens = self.tokenizer.encode(observation)
        admissible = info["admissible_ids"]
        if agent.policy == "epsilon_greedy":
            self.policy.epsilon = linear_schedule(
                agent.epsilon_start, agent.epsilon_end, agent.epsilon_decay_steps, self.step
            )
        q = self.learner.q_values([tokens], [admissible])[0]
        chosen = self.policy.select(q)

        f, rating = math.nan, None
        if self.critic is not None and self.episode_step % self.query_every == 0:
            query = critic_query(env, observation)
            values = self.critic.score([query])[0]
            if self.method.vas:
                f = float(values[chosen])  # NaN when the critic failed: VAS skips it
            if self.method.rs:
                rating = (
                    rating_from_values(values, chosen)
                    if self.critic.rates_by_scores
                    else self.critic.rate(query, query.actions[chosen])
                )

        next_observation, reward, terminated, truncated, next_info = env.step(
            info["admissible"][chosen]
        )
        if self.method.rs:
            reward = shaped_reward(reward, rating, self.config.shaping.rs_eta)
        self.replay.add(
            Transition(
                obs=tokens,
                action=tuple(admissible[chosen]),
                reward=reward,
                next_obs=self.tokenizer.encode(next_observation),
                terminated=terminated,
                next_admissible=next_info["admissible_ids"],
                f=f,
                admissible=admissible,
            )
        )
        self.episode_step += 1
        if terminated or truncated:
            self.episodes += 1
            self.recent_successes.append(float(next_info["success"]))
            next_observation, next_info = env.reset()
            self.observation, self.info = next_observation, next_info
            self._begin_episode()
        else:
            self.observation, self.info = next_observation, next_info

    # -- learning --------------------------------------------------------------------------
    def _should_learn(self) -> bool:
        agent = self.config.agent
        return (
            self.step >= agent.learning_starts
            and self.step % agent.update_every == 0
            and len(self.replay) >= agent.batch_size
        )

    def _learn(self) -> None:
        batch = self.replay.sample(self.config.agent.batch_size, self.replay_rng)
        stats = self.learner.update(batch)
        self.replay.update_priorities(batch.indices, stats.pop("td_errors"))
        self.train_stats.append(stats)

    def _pretrain_vis(self) -> None:
        shaping = self.config.shaping
        collector = HouseholdEnv(
            self.config.task, "train", self.config.scene, self.config.max_episode_steps
        )
        if shaping.demos:
            samples = collect_demos(collector, shaping.demos, shaping.vis_observations)
            self._say(f"VIS: asking the critic about {len(samples)} observations")
            values = self.critic.score([s.query for s in samples])
        else:
            samples, values = collect(
                collector, shaping.vis_observations, self.vis_rng, self.critic, shaping.vis_epsilon
            )
        self.vis_summary = pretrain(
            self.learner,
            self.tokenizer,
            samples,
            values,
            shaping.vis_updates,
            shaping.vis_batch,
            self.vis_rng,
        )
        self._say(
            f"VIS: pre-trained on {int(self.vis_summary['vis_pairs'])} pairs, loss "
            f"{self.vis_summary['vis_loss_first']:.4f} -> "
            f"{self.vis_summary['vis_loss_last']:.4f}"
        )

    # -- evaluation ------------------------------------------------------------------------
    def _greedy_choice(self, observation: str, info: dict) -> int:
        if not self.method.learns:  # LLM-greedy: argmax f
            values = self.critic.score([critic_query(self.eval_env, observation)])[0]
            return int(np.argmax(np.nan_to_num(values, nan=-1.0)))
        tokens = self.tokenizer.encode(observation)
        return self.greedy.select(self.learner.q_values([tokens], [info["admissible_ids"]])[0])

    def _evaluate(self) -> None:
        result = evaluate(
            self.eval_env, self._greedy_choice, self.config.eval_episodes, self.config.agent.gamma
        )
        row: dict[str, Any] = {
            "step": self.step,
            "success_rate": result.success_rate,
            "mean_return": result.mean_return,
            "mean_length": result.mean_length,
            "episodes": result.episodes,
            "optimal_length": result.optimal_length,
            "wall_time": time.perf_counter() - self.started,
            "train_episodes": self.episodes,
            "train_success_rate": (
                float(np.mean(self.recent_successes)) if self.recent_successes else None
            ),
        }
        for name in ("loss", "td_loss", "vas_loss", "mean_q"):
            values = [s[name] for s in self.train_stats]
            row[name] = float(np.mean(values)) if values else None
        self.train_stats = []
        critic = self._critic_stats()
        if critic is not None:
            row.update(
                critic_queries=critic["queries"],
                critic_hits=critic["hits"],
                critic_failures=critic["failures"],
                critic_tokens=critic["prompt_tokens"] + critic["completion_tokens"],
                critic_cost_usd=critic["cost_usd"],
            )
        self.rows.append(row)
        self.folder.write_metrics(self.rows)
        for tag, name in TENSORBOARD_TAGS.items():
            if row.get(name) is not None:
                self.writer.add_scalar(tag, row[name], self.step)
        progress = getattr(self, "progress", None)
        if progress is not None:
            progress.set_postfix(success=f"{result.success_rate:.2f}", refresh=False)
        elif self.step == 0:
            self._say(f"step 0: success rate {result.success_rate:.2f}")

    def _critic_stats(self) -> dict[str, Any] | None:
        """The critic's counters over the whole run, across resumes."""
        if self.critic is None:
            return None
        stats = self.critic.stats.as_dict()
        for name, value in self.critic_stats_before.items():
            if isinstance(value, int | float) and name in stats and name != "ms_per_query":
                stats[name] += value
        stats["ms_per_query"] = (
            1000.0 * stats["seconds"] / stats["queries"] if stats["queries"] else None
        )
        return stats

    # -- checkpoints -----------------------------------------------------------------------
    def _checkpoint(self) -> None:
        payload = {
            "config": self.config.to_dict(),
            "step": self.step,
            "episodes": self.episodes,
            "recent_successes": list(self.recent_successes),
            "rows": self.rows,
            "train_stats": self.train_stats,
            "vis_summary": self.vis_summary,
            "wall_time": time.perf_counter() - self.started,
            "tokenizer": self.tokenizer.to_dict(),
            "learner": self.learner.state_dict(),
            "replay": self.replay.state_dict(),
            "policy": self.policy.state_dict(),
            "rng": ckpt.capture_rng({"replay": self.replay_rng, "vis": self.vis_rng}),
            "env": self.env.snapshot(),
            "episode_step": self.episode_step,
            "query_every": self.query_every,
            "critic_stats": self._critic_stats(),
        }
        ckpt.save_atomic(payload, self.folder.checkpoint_path)

    def _resume(self) -> int:
        saved = ckpt.load(self.folder.checkpoint_path)
        self.step = saved["step"]
        self.episodes = saved["episodes"]
        self.recent_successes.extend(saved["recent_successes"])
        self.rows = saved["rows"]
        self.train_stats = saved["train_stats"]
        self.vis_summary = saved["vis_summary"]
        self.wall_offset = saved["wall_time"]
        self.learner.load_state_dict(saved["learner"])
        self.replay.load_state_dict(saved["replay"])
        self.policy.load_state_dict(saved["policy"])
        ckpt.restore_rng(saved["rng"], {"replay": self.replay_rng, "vis": self.vis_rng})
        self.observation, self.info = self.env.restore(saved["env"])
        self.episode_step = saved["episode_step"]
        self.query_every = saved["query_every"]
        self.critic_stats_before = saved["critic_stats"] or {}
        self.folder.write_metrics(self.rows)
        self._say(f"resumed {self.folder.path} at step {self.step}")
        return self.step

    def _say(self, message: str) -> None:
        if not self.quiet:
            tqdm.write(message)


def _summary_writer(path: Path, purge_step: int | None):
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(path), purge_step=None if purge_step is None else purge_step + 1)


def train(config: RunConfig, out: str | Path, *, quiet: bool = False) -> RunResult:
    """Run (or resume, or skip when finished) one run into ``out``."""
    trainer = Trainer(config, out, quiet=quiet)
    try:
        return trainer.run()
    finally:
        if trainer.critic is not None:
            trainer.critic.close()
