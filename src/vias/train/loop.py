"""One run of Algorithm 1: VIS pre-training, the training loop, evaluation, checkpoints.

    initialization (VIS):  D_init <- {(o, a, f)} from observations met before training;
                           minimise (f - Q(o, a))^2 (Eq. 3); sync the target network
    training:              act by softmax over Q among the admissible actions (every
                           N-th episode greedily, with greedy_episode_every = N); every
                           k steps ask the critic for f of every admissible action; store
                           (o, a, r, o', terminated, A(o'), f); update Q on a prioritized
                           mini-batch with TD + lambda (f - Q)^2 (Eq. 4, 5), plus Eq. 3 on a
                           sample of D_init when init_weight > 0; RS adds eta * rating to r
    evaluation:            at step 0 and every ``eval_every`` steps, greedy episodes on the
                           protocol's test instances (Section 5.3)

Everything a run needs to continue lives in its checkpoint (networks, optimizer, replay,
every random generator, the environment's state and counters), so a run killed at any
moment and resumed gives the same metrics as one that was never interrupted.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from vias.agent import Tokenizer, Transition, make_policy, make_replay, torch_setup
from vias.agent.learner import CriticPairWeights
from vias.agent.policy import linear_schedule
from vias.agent.replay.init_buffer import InitBuffer
from vias.agent.replay.n_step import NStepFolder
from vias.agent.runtime import device_record
from vias.agent.tokenizer import FILLER_WORDS
from vias.critics.base import rating_from_values
from vias.methods import evidence, get_method
from vias.methods.rs import shaped_reward
from vias.methods.vas import query_interval
from vias.methods.vis import (
    Step,
    StopRule,
    collect,
    collect_demos,
    collection_agreement,
    consistency_trust,
    critic_consistency,
    critic_query,
    fitted_values,
    init_buffer,
    mean_value,
    pretrain,
    ranked_share,
)
from vias.train import checkpoint as ckpt
from vias.train.build import build_learner
from vias.train.config import RunConfig
from vias.train.evaluate import evaluate
from vias.train.folder import RunFolder
from vias.train.queries import asks_in_training
from vias.train.timing import PhaseTimer, TimedCritic
from vias.train.vis_share import VisShare, vis_key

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
        self.env = config.make_env("train")
        self.eval_envs = [config.make_env("test") for _ in range(config.eval_episodes)]
        agent = config.agent
        self.tokenizer = Tokenizer(self.env.vocabulary_words(), max_len=agent.max_tokens,
                                   skip=FILLER_WORDS if agent.drop_fillers else ())
        self.learner = build_learner(agent, self.tokenizer, self.env, seed=config.seed)
        self.replay = make_replay(agent)
        self.n_step = NStepFolder(agent.n_step, agent.gamma)  # one-step transitions -> N-step
        self.policy = make_policy(agent, seed=config.seed)
        self.greedy = make_policy(agent, greedy=True)
        self.replay_rng = np.random.default_rng([config.seed, 1])
        self.vis_rng = np.random.default_rng([config.seed, 2])
        self.init_rng = np.random.default_rng([config.seed, 3])
        self.init_buffer: InitBuffer | None = None  # D_init, once VIS has collected it
        self.visits = evidence.VisitCounts()  # n(o, a) of the agent's own steps
        # critic_trust = "agreement": f of each action taken beside the return that followed,
        # from VIS's collection and the training episodes, and the weight it last gave
        self.agreement = evidence.ReturnAgreement(agent.gamma)
        self.agreement_weight = 1.0
        self.tracks_agreement = agent.critic_trust == "agreement"
        self.asks_in_training = asks_in_training(self.method, config)
        self.timer = PhaseTimer()  # CPU seconds per phase, saved in checkpoints and results
        critic = critic if critic is not None else self._make_critic()
        self.critic = None if critic is None else TimedCritic(critic, self.timer)
        self.budget = getattr(critic, "budget", None)  # QueryBudget of a cached critic
        if self.budget is not None and self.budget.on_reached is None:
            self.budget.on_reached = self._say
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
        from vias.critics.budget import QueryBudget
        from vias.critics.options import constructor_options
        from vias.critics.spec import make_critic

        config = self.config
        budget = QueryBudget(config.critic_budget, config.critic_cost_budget)
        critic = make_critic(
            config.critic,
            cache_path=config.critic_cache,
            offline=config.critic_offline,
            gamma=config.agent.gamma,
            seed=config.seed,
            budget=budget if budget.limited else None,
            **constructor_options(config.critic, config.critic_options),
        )  # checks the critic: an unreachable server or a missing key fails here
        return critic

    # -- the run ---------------------------------------------------------------------------
    def run(self) -> RunResult:
        with self.folder.hold():  # one writer per run folder: RunBusy when another trains it
            return self._run()

    def _run(self) -> RunResult:
        folder = self.folder
        folder.prepare(self.config)
        if folder.finished:
            self._say(f"{folder.path}: this run has finished; nothing to do")
            return RunResult(folder.path, True, None, folder.read_metrics(), None)
        resumed_from = self._resume() if folder.has_checkpoint else None
        self.started = time.perf_counter() - self.wall_offset
        self.writer = _summary_writer(folder.events_path, purge_step=resumed_from)
        try:
            if resumed_from is None:
                self._initialize()
            self._train()
        finally:
            self.writer.close()
        critic_stats = self._critic_stats()
        device = device_record(self.learner.device)  # empty on the CPU: its results unchanged
        if critic_stats is not None:
            self._say(_spent(critic_stats, self._budget_record()))
        folder.write_json(
            folder.result_path,
            {
                **({"device": device} if device else {}),
                "steps": self.step,
                "episodes": self.episodes,
                "final": self.rows[-1],
                "critic": critic_stats,
                "critic_budget": self._budget_record(),
                "critic_config": None if self.critic is None else self.critic.config(),
                "vis": self.vis_summary,
                "wall_time": time.perf_counter() - self.started,
                "cpu_seconds": self.timer.seconds,
            },
        )
        return RunResult(folder.path, True, resumed_from, self.rows, critic_stats)

    def _initialize(self) -> None:
        """Before the first step: VIS pre-training, the step-0 evaluation, the first episode."""
        if self.method.vis:
            self._vis()
            if self.config.agent.fresh_optimizer:
                self.learner.reset_optimizer()
        self.observation, self.info = self.env.reset(seed=self.config.seed)
        self._begin_episode()
        with self.timer.phase("evaluation"):
            self._evaluate()
        with self.timer.phase("checkpoints"):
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
            timer = self.timer
            while self.step < total:
                self._env_step()
                self.step += 1
                progress.update(1)
                if self._should_learn():
                    with timer.phase("td_updates"):
                        self._learn()
                if self.step % config.eval_every == 0 or self.step == total:
                    with timer.phase("evaluation"):
                        self._evaluate()
                if self.step % config.checkpoint_every == 0 or self.step == total:
                    with timer.phase("checkpoints"):
                        self._checkpoint()

    # -- acting ----------------------------------------------------------------------------
    def _begin_episode(self) -> None:
        self.episode_step = 0
        optimal = self.info["instance"]["optimal_length"]
        self.query_every = query_interval(
            optimal, self.config.shaping.query_every, self.config.shaping.query_fraction
        )

    def _env_step(self) -> None:
        env, agent, timer = self.env, self.config.agent, self.timer
        observation, info = self.observation, self.info
        with timer.phase("acting"):
            tokens = self.tokenizer.encode(observation)
            admissible = info["admissible_ids"]
            if agent.policy == "epsilon_greedy":
                self.policy.epsilon = linear_schedule(
                    agent.epsilon_start, agent.epsilon_end, agent.epsilon_decay_steps, self.step
                )
            if self._greedy_episode():  # the evaluation's policy, where it goes
                chosen = self.greedy.select(
                    self.learner.policy_q_values([tokens], [admissible])[0])
            else:
                q = self.learner.q_values([tokens], [admissible])[0]
                chosen = self.policy.select(q)

        f, f_admissible, rating, f_seen = math.nan, None, None, math.nan
        if (self.critic is not None and self.asks_in_training
                and self.episode_step % self.query_every == 0):
            query = critic_query(env, observation)
            values = self.critic.score([query])[0]
            f_seen = float(values[chosen])
            if self.method.vas:
                f = float(values[chosen])  # NaN when the critic failed: VAS skips it
                f_admissible = values
            if self.method.rs:
                rating = (
                    rating_from_values(values, chosen)
                    if self.critic.rates_by_scores
                    else self.critic.rate(query, query.actions[chosen])
                )

        with timer.phase("environment"):
            self._store_step(env, chosen, tokens, admissible, f, f_admissible, rating,
                             f_seen)

    def _greedy_episode(self) -> bool:
        """Whether this training episode is acted greedily (``greedy_episode_every``): the
        last of every N episodes, so a resumed run knows it from the episode count."""
        every = self.config.agent.greedy_episode_every
        return every > 0 and self.episodes % every == every - 1

    def _store_step(self, env, chosen, tokens, admissible, f, f_admissible, rating,
                    f_seen) -> None:
        """Take the chosen action, store the transition, begin a new episode at its end."""
        info = self.info
        next_observation, reward, terminated, truncated, next_info = env.step(
            info["admissible"][chosen]
        )
        if self.tracks_agreement:
            self.agreement.add_step(f_seen, reward, terminated or truncated)
        if self.method.rs:
            reward = shaped_reward(reward, rating, self.config.shaping.rs_eta)
        step = Transition(
            obs=tokens,
            action=tuple(admissible[chosen]),
            reward=reward,
            next_obs=self.tokenizer.encode(next_observation),
            terminated=terminated,
            next_admissible=next_info["admissible_ids"],
            f=f,
            admissible=admissible,
            f_admissible=() if f_admissible is None else f_admissible,
        )
        for transition in self.n_step.push(step, episode_over=terminated or truncated):
            self.replay.add(transition)
        if self.config.agent.critic_decay == "visits":
            self.visits.add(tokens, admissible[chosen])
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
        agent = self.config.agent
        batch = self.replay.sample(agent.batch_size, self.replay_rng)
        decay = (0.5 ** (self.step / agent.critic_half_life)
                 if agent.critic_decay == "schedule" else 1.0)
        init, trust = None, self._critic_trust() * decay
        vas_trust = self._vas_trust() * decay
        if self.init_buffer is not None and agent.init_weight * trust > 0:
            init = self.init_buffer.sample(agent.init_batch, self.init_rng)
        pairs = None
        if agent.critic_decay == "visits" and self.critic is not None:
            admissible, taken = evidence.batch_critic_weights(self.visits, batch,
                                                              agent.prior_visits)
            pairs = CriticPairWeights(admissible, taken, None if init is None else
                                      evidence.init_critic_weights(self.visits, init,
                                                                   agent.prior_visits))
        stats = self.learner.update(batch, init, trust, pairs, vas_trust)
        self.replay.update_priorities(batch.indices, stats.pop("td_errors"))
        self.train_stats.append(stats)

    def _vis(self) -> None:
        """VIS, or the same VIS that another run of the sweep has already computed."""
        share = None
        if self.config.vis_share:
            share = VisShare(self.config.vis_share, vis_key(self.config))
            saved = share.acquire()
            if saved is not None:
                self._load_vis(saved)
                self._say(f"VIS: loaded the pre-training shared in {share.path}")
                return
        try:
            self._pretrain_vis()
        except BaseException:
            if share is not None:
                share.release()
            raise
        if share is not None:
            share.save({
                "learner": self.learner.state_dict(),
                "init_buffer": self.init_buffer.state_dict(),
                "vis_rng": self.vis_rng.bit_generator.state,
                "vis_summary": self.vis_summary,
                "critic_stats": self._critic_stats(),
                "agreement": self.agreement.state_dict(),
                "critic_budget": self._budget_state(),
            })

    def _load_vis(self, saved: dict[str, Any]) -> None:
        self.learner.load_state_dict(saved["learner"])
        self.init_buffer = InitBuffer()
        self.init_buffer.load_state_dict(saved["init_buffer"])
        self.vis_rng.bit_generator.state = saved["vis_rng"]
        self.vis_summary = dict(saved["vis_summary"])
        if "critic_ranked_share" not in self.vis_summary:  # shares saved before it was measured
            self.vis_summary["critic_ranked_share"] = ranked_share(self.init_buffer.values)
        if saved.get("agreement") is not None:  # shares saved before the agreement lack it
            self.agreement.load_state_dict(saved["agreement"])
            self.agreement_weight = self.agreement.weight(
                self.config.agent.agreement_tolerance)
        self.vis_summary["critic_trust"] = self._critic_trust()  # this run's trust settings
        self.vis_summary["critic_vas_trust"] = self._vas_trust()
        for name, value in (saved["critic_stats"] or {}).items():  # the queries VIS made
            if isinstance(value, int | float) and name != "ms_per_query":
                self.critic_stats_before[name] = self.critic_stats_before.get(name, 0) + value
        self._load_budget(saved.get("critic_budget"))  # as if this run had asked them

    def _pretrain_vis(self) -> None:
        shaping = self.config.shaping
        collector = self.config.make_env("train", shaping.vis_episode_steps)
        steps: list[Step] = []
        timer = self.timer
        stop = None if shaping.vis_patience is None else StopRule(
            shaping.vis_patience, shaping.vis_holdout, shaping.vis_check_every,
            shaping.vis_min_improvement)
        patience = shaping.vis_collect_patience
        with timer.phase("vis_collection"):
            if shaping.demos:
                samples = collect_demos(collector, shaping.demos, shaping.vis_observations, steps)
                self._say(f"VIS: asking the critic about {len(samples)} observations")
                values = self.critic.score([s.query for s in samples])
            else:
                samples, values = collect(
                    collector, shaping.vis_observations, self.vis_rng, self.critic,
                    shaping.vis_epsilon, steps=steps, patience=patience,
                )
            answers = {s.query.observation: v for s, v in zip(samples, values, strict=True)}
            admissible = {s.query.observation: s.admissible_ids for s in samples}
            self.init_buffer = init_buffer(self.tokenizer, samples, values)
        shrinks = shaping.vis_trust
        prior = (mean_value(self.learner, self.init_buffer)
                 if shrinks and shaping.vis_prior == "network" else None)
        with timer.phase("vis_updates"):
            summary = pretrain(
                self.learner, self.init_buffer, shaping.vis_updates, shaping.vis_batch,
                self.vis_rng, stop=stop, averaging=shaping.vis_averaging,
            )
        round_updates = max(
            1, round(shaping.vis_updates * shaping.vis_round_observations
                     / shaping.vis_observations)
        )
        for _ in range(2, shaping.vis_rounds + 1):  # DAgger: where the agent's own mistakes lead
            with timer.phase("vis_collection"):
                more, more_values = collect(
                    collector, shaping.vis_round_observations, self.vis_rng, self.critic,
                    shaping.vis_round_epsilon, greedy=self._round_greedy(), known=answers.keys(),
                    steps=steps, patience=patience,
                )
                answers.update((s.query.observation, v) for s, v in zip(more, more_values,
                                                                        strict=True))
                admissible.update((s.query.observation, s.admissible_ids) for s in more)
                init_buffer(self.tokenizer, more, more_values, self.init_buffer)
            with timer.phase("vis_updates"):
                last = pretrain(
                    self.learner, self.init_buffer, round_updates, shaping.vis_batch,
                    self.vis_rng, stop=stop, averaging=shaping.vis_averaging,
                )
            summary.update(vis_loss_last=last["vis_loss_last"], vis_pairs=last["vis_pairs"],
                           vis_observations=last["vis_observations"],
                           vis_updates_run=summary["vis_updates_run"] + last["vis_updates_run"])
        self.learner.finish_pretraining()  # the average of the weights, with vis_averaging
        summary["vis_rounds"] = float(shaping.vis_rounds)
        agent = self.config.agent
        summary["critic_consistency"] = critic_consistency(steps, answers, agent.gamma)
        summary["critic_ranked_share"] = ranked_share(answers.values())
        self.agreement = collection_agreement(steps, answers, agent.gamma)
        summary["critic_agreement"] = self.agreement.correlation()
        summary["critic_agreement_pairs"] = float(len(self.agreement))
        self.agreement_weight = self.agreement.weight(agent.agreement_tolerance)
        if shrinks:  # the fit kept whole, then shrunk as far as it is trusted
            if shaping.vis_prior == "critic":
                prior = self.init_buffer.mean_value()
            fitted = critic_consistency(
                steps, fitted_values(self.learner, self.tokenizer, admissible), agent.gamma)
            trust = (self.agreement_weight if shaping.vis_trust_measure == "agreement"
                     else consistency_trust(fitted, agent.trust_tolerance))
            self.learner.shrink_values(prior, trust)
            self.init_buffer.shrink(prior, trust)
            summary.update(vis_prior=prior, vis_fitted_consistency=fitted, vis_value_trust=trust)
        self.vis_summary = summary
        summary["critic_trust"] = self._critic_trust()
        summary["critic_vas_trust"] = self._vas_trust()
        agreement_said = (f"rank agreement with the returns {summary['critic_agreement']:.3f} "
                          f"over {int(summary['critic_agreement_pairs'])} steps")
        residual_said = f"Bellman residual {summary['critic_consistency']:.3f}"
        if summary["critic_ranked_share"] == 0.0:
            residual_said += " (it ranks no action above another)"
        evidence_said = {"agreement": agreement_said,
                         "evidence": f"{residual_said} and {agreement_said}"}.get(
                             agent.critic_trust, residual_said)
        weighed = "its terms weigh"
        if agent.critic_trust in ("consistency-init", "evidence"):
            weighed = (f"VAS's term weighs x{summary['critic_vas_trust']:.2f} and D_init's "
                       "term")
        shrink_said = ""
        if shrinks:
            measured = ("by that agreement" if shaping.vis_trust_measure == "agreement"
                        else f"the fit's residual {summary['vis_fitted_consistency']:.3f}, so")
            shrink_said = (f"; {measured} its values shrink x{summary['vis_value_trust']:.2f} "
                           f"around {summary['vis_prior']:.3f}")
        self._say(
            f"VIS: pre-trained on {int(summary['vis_pairs'])} pairs of "
            f"{int(summary['vis_observations'])} observations in "
            f"{int(summary['vis_updates_run'])} updates, loss "
            f"{summary['vis_loss_first']:.4f} -> {summary['vis_loss_last']:.4f}; the critic's "
            f"{evidence_said}, so {weighed} x{summary['critic_trust']:.2f} in training"
            f"{shrink_said}"
        )

    def _critic_trust(self) -> float:
        """The factor of Eq. 3's term on D_init in training (and of VAS's lambda under
        ``consistency`` and ``agreement``): 1, faded by the critic's own Bellman residual, so
        that answers that are not returns do not hold the learner back. 1 under ``constant``
        and where no residual was measured (no VIS); under ``agreement`` the weight of the
        critic's rank agreement with the returns observed so far (``_evaluate`` renews it);
        under ``evidence`` 0 for a critic that ranked no action above another in any state
        of D_init, whose small residual says nothing about its knowledge."""
        agent = self.config.agent
        summary = self.vis_summary or {}
        residual = summary.get("critic_consistency", float("nan"))
        if agent.critic_trust == "constant":
            return 1.0
        if agent.critic_trust == "agreement":
            return self.agreement_weight
        if agent.critic_trust == "evidence" and summary.get("critic_ranked_share") == 0.0:
            # answers tied in every state leave Eq. 3 only a level to hold Q at, against TD
            return 0.0
        return consistency_trust(residual, agent.trust_tolerance)

    def _vas_trust(self) -> float:
        """The factor of VAS's lambda: under ``evidence`` the agreement weight of VIS's
        collection (1 unless the critic's ranking goes against the returns: a critic whose
        answers help by their level or their ranking keeps its term whole, one whose
        ranking harms is turned down; 1 without VIS), whole under ``consistency-init``, else
        the factor of the D_init term."""
        kind = self.config.agent.critic_trust
        if kind == "evidence":
            return self.agreement_weight
        if kind == "consistency-init":
            return 1.0
        return self._critic_trust()

    def _round_greedy(self) -> Callable[[str, dict, Any], int]:
        """The pre-trained agent's own greedy choice (the collector of a later VIS round).

        The weights do not change while a round collects, and its walk revisits the states it
        knows many times for each new one, so each state's choice is computed once a round:
        the same choices, without most of the forward passes (four in five on Prepare Food).
        """
        choices: dict[tuple[str, bytes], int] = {}

        def greedy(observation: str, info: dict, values) -> int:
            admissible = info["admissible_ids"]
            key = (observation, np.ascontiguousarray(admissible).tobytes())
            if key not in choices:
                tokens = self.tokenizer.encode(observation)
                q = self.learner.q_values([tokens], [admissible])[0]
                choices[key] = int(np.argmax(q))
            return choices[key]

        return greedy

    # -- evaluation ------------------------------------------------------------------------
    def _greedy_choices(self, envs, observations, infos) -> list[int]:
        """The evaluation policy for a batch of states: greedy on Q (one forward pass), or
        for LLM-greedy on the critic's values."""
        if not self.method.learns:  # LLM-greedy: argmax f
            values = self.critic.score([critic_query(e, o) for e, o in zip(envs, observations,
                                                                            strict=True)])
            return [int(np.argmax(np.nan_to_num(v, nan=-1.0))) for v in values]
        tokens = [self.tokenizer.encode(o) for o in observations]
        q = self.learner.policy_q_values(tokens, [info["admissible_ids"] for info in infos])
        return [self.greedy.select(values) for values in q]

    def _evaluate(self) -> None:
        agent = self.config.agent
        if agent.critic_trust == "agreement" and self.step > 0:
            self.agreement_weight = self.agreement.weight(agent.agreement_tolerance)
        result = evaluate(
            self.eval_envs, self._greedy_choices, self.config.eval_episodes,
            self.config.agent.gamma,
        )
        row: dict[str, Any] = {
            "step": self.step,
            "success_rate": result.success_rate,
            "mean_return": result.mean_return,
            "mean_length": result.mean_length,
            "episodes": result.episodes,
            "optimal_length": result.optimal_length,
            "wall_time": time.perf_counter() - self.started,
            "cpu_seconds": sum(self.timer.seconds.values()),  # in the run's phases so far
            "train_episodes": self.episodes,
            "train_success_rate": (
                float(np.mean(self.recent_successes)) if self.recent_successes else None
            ),
        }
        for name in ("loss", "td_loss", "vas_loss", "init_loss", "mean_q"):
            values = [s[name] for s in self.train_stats]
            row[name] = float(np.mean(values)) if values else None
        self.train_stats = []
        critic = self._critic_stats()
        if critic is not None and (self.method.vas or self.method.vis):
            row["critic_weight"] = self._critic_trust()  # the factors of its terms from here on
            if self.method.vas:
                row["vas_weight"] = self._vas_trust()
            if agent.critic_trust == "agreement":
                row["critic_agreement"] = self.agreement.correlation()
        if critic is not None:
            row.update(
                critic_queries=critic["queries"],
                critic_hits=critic["hits"],
                critic_failures=critic["failures"],
                critic_tokens=critic["prompt_tokens"] + critic["completion_tokens"],
                critic_cost_usd=critic["cost_usd"],
                critic_requests=critic["requests"],
            )
            budget = self._budget_record()
            if budget is not None:
                row.update(critic_unasked=budget["unasked"],
                           critic_over_budget=int(budget["reached"]),
                           critic_budget_left=(budget["queries_left"]
                                               if budget["queries_left"] is not None
                                               else budget["cost_left"]))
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

    def _budget_record(self) -> dict[str, Any] | None:
        """The critic budget's limits and state (None without a budget)."""
        if self.budget is None:
            return None
        cost_now = self.critic.inner_cost()
        return {"queries": self.budget.queries, "cost": self.budget.cost,
                **self.budget.state_dict(cost_now),
                "queries_left": self.budget.queries_left(),
                "cost_left": self.budget.cost_left(cost_now)}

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
        # a resumed run starts without the acting GRU's kept states; so does this one
        self.learner.forget_sequences()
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
            "n_step_pending": self.n_step.state_dict(),
            "policy": self.policy.state_dict(),
            "init_buffer": None if self.init_buffer is None else self.init_buffer.state_dict(),
            "visits": self.visits.state_dict(),
            "agreement": self.agreement.state_dict(),
            "agreement_weight": self.agreement_weight,
            "rng": ckpt.capture_rng(self._generators()),
            "env": self.env.snapshot(),
            "episode_step": self.episode_step,
            "query_every": self.query_every,
            "critic_stats": self._critic_stats(),
            "critic_budget": self._budget_state(),
            "cpu_seconds": dict(self.timer.seconds),
        }
        self.folder.save_checkpoint(payload)

    def _budget_state(self) -> dict[str, Any] | None:
        return None if self.budget is None else self.budget.state_dict(self.critic.inner_cost())

    def _load_budget(self, state: dict[str, Any] | None) -> None:
        if self.budget is not None and state is not None:  # what was spent stays spent
            self.budget.load_state_dict(state, self.critic.inner_cost())

    def _resume(self) -> int:
        saved = self.folder.load_checkpoint()  # or the previous one, when the latest is damaged
        self.step = saved["step"]
        self.episodes = saved["episodes"]
        self.recent_successes.extend(saved["recent_successes"])
        self.rows = saved["rows"]
        self.train_stats = saved["train_stats"]
        self.vis_summary = saved["vis_summary"]
        self.wall_offset = saved["wall_time"]
        self.learner.load_state_dict(saved["learner"])
        self.replay.load_state_dict(saved["replay"])
        if saved.get("n_step_pending") is not None:  # checkpoints from before n_step
            self.n_step.load_state_dict(saved["n_step_pending"])
        self.policy.load_state_dict(saved["policy"])
        if saved["init_buffer"] is not None:
            self.init_buffer = InitBuffer()
            self.init_buffer.load_state_dict(saved["init_buffer"])
        if saved.get("visits") is not None:
            self.visits.load_state_dict(saved["visits"])
        if saved.get("agreement") is not None:  # checkpoints from before the agreement
            self.agreement.load_state_dict(saved["agreement"])
            self.agreement_weight = saved["agreement_weight"]
        ckpt.restore_rng(saved["rng"], self._generators())
        self.observation, self.info = self.env.restore(saved["env"])
        self.episode_step = saved["episode_step"]
        self.query_every = saved["query_every"]
        self.critic_stats_before = saved["critic_stats"] or {}
        self._load_budget(saved.get("critic_budget"))
        self.timer.load(saved.get("cpu_seconds", {}))
        self.folder.write_metrics(self.rows)
        self._say(f"resumed {self.folder.path} at step {self.step}")
        return self.step

    def _generators(self) -> dict[str, np.random.Generator]:
        return {"replay": self.replay_rng, "vis": self.vis_rng, "init": self.init_rng}

    def _say(self, message: str) -> None:
        if not self.quiet:
            tqdm.write(message)


def _spent(stats: dict[str, Any], budget: dict[str, Any] | None) -> str:
    """The line a run ends with: what its critic answered and what that cost."""
    unasked = budget["unasked"] if budget else 0
    asked = stats["queries"] - stats["hits"] - unasked
    text = (f"critic: {stats['queries']} queries, {stats['hits']} from the cache, {asked} "
            f"asked ({stats['requests']} requests, {stats['failures']} failed)")
    if budget and budget["reached"]:
        text += f", {unasked} left unasked by the budget"
    tokens = stats["prompt_tokens"] + stats["completion_tokens"]
    if tokens:
        text += (f"; {stats['prompt_tokens']} prompt + {stats['completion_tokens']} answer "
                 f"tokens, cost {stats['cost_usd']:.4f}")
    return text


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
