import json

import numpy as np
import pytest
import torch

from vias.agent import AgentConfig, TDQNLearner, Tokenizer, Transition, collate
from vias.agent.network import action_values
from vias.agent.policy import score_actions
from vias.critics.oracle import OracleCritic
from vias.home.env import HouseholdEnv
from vias.methods import METHODS, PAPER_METHODS, get_method
from vias.methods.evidence import agreement_weight
from vias.methods.rs import shaped_reward
from vias.methods.vas import query_interval
from vias.methods.vis import (
    collect,
    consistency_trust,
    critic_query,
    init_buffer,
    pretrain,
    ranked_share,
)
from vias.train.loop import train


def test_the_paper_methods_switch_on_what_the_paper_says():
    assert PAPER_METHODS == ("tdqn", "tdqn-rs", "tdqn-vis", "tdqn-vas", "tdqn-vias")
    flags = {name: (m.vis, m.vas, m.rs, m.learns) for name, m in METHODS.items()}
    assert flags["tdqn"] == (False, False, False, True)
    assert flags["tdqn-vias"] == (True, True, False, True)
    assert flags["tdqn-vias-rs"] == (True, True, True, True)
    assert flags["llm-greedy"] == (False, False, False, False)
    assert not get_method("tdqn").uses_critic and get_method("llm-greedy").uses_critic
    with pytest.raises(ValueError, match="unknown method"):
        get_method("tdqn+magic")


@pytest.mark.parametrize(
    ("length", "every", "expected"),
    [(8, None, 4), (5, None, 2), (1, None, 1), (8, 3, 3), (8, 0, 1)],
)
def test_query_interval_follows_the_optimal_plan_length(length, every, expected):
    assert query_interval(length, every) == expected


def test_reward_shaping_adds_eta_times_the_rating():
    assert shaped_reward(1.0, 1, 0.1) == pytest.approx(1.1)
    assert shaped_reward(0.0, -1, 0.1) == pytest.approx(-0.1)
    assert shaped_reward(0.0, None, 0.1) == 0.0


def test_llm_greedy_with_the_exact_oracle_solves_every_instance_optimally(tmp_path, tiny):
    result = train(
        tiny(method="llm-greedy", critic="oracle", eval_episodes=10), tmp_path / "g", quiet=True
    )
    (row,) = result.metrics
    assert row["step"] == 0 and row["success_rate"] == 1.0
    assert row["mean_length"] == pytest.approx(row["optimal_length"])


def _learner(env, tokenizer, **config):
    config = {"vas_actions": "taken", **config}  # the batches below carry the taken f only
    return TDQNLearner(
        AgentConfig(hidden_size=32, embedding_dim=16, **config),
        tokenizer.vocab_size,
        len(env.templates),
        len(env.object_vocabulary),
        env.template_arity,
        seed=0,
        goal_token=tokenizer.ids["obs"],
    )


def test_vis_pretraining_lowers_the_critic_error():
    env = HouseholdEnv("setup-table")
    tokenizer = Tokenizer(env.vocabulary_words())
    samples, values = collect(env, 40, np.random.default_rng(0), OracleCritic(), epsilon=0.5)
    learner = _learner(env, tokenizer)

    def error():
        q = learner.q_values(
            [tokenizer.encode(s.query.observation) for s in samples],
            [s.admissible_ids for s in samples],
        )
        return float(np.mean([np.mean((f - qq) ** 2) for f, qq in zip(values, q, strict=True)]))

    before = error()
    summary = pretrain(
        learner,
        init_buffer(tokenizer, samples, values),
        updates=60,
        batch_observations=8,
        rng=np.random.default_rng(1),
    )
    assert error() < 0.25 * before
    assert summary["vis_loss_last"] < summary["vis_loss_first"]
    # the target network was synced: it scores like the online network
    tokens = [tokenizer.encode(samples[0].query.observation)]
    np.testing.assert_allclose(
        score_actions(learner.target, tokens, [samples[0].admissible_ids], learner.arity)[0],
        learner.q_values(tokens, [samples[0].admissible_ids])[0],
        rtol=1e-5,
        atol=1e-6,
    )


def _batch_with_f(env, tokenizer, f):
    observation, info = env.reset(options={"instance_seed": 0})
    query = critic_query(env, observation)
    chosen = 0
    nxt, reward, terminated, _, next_info = env.step(query.actions[chosen])
    transition = Transition(
        tokenizer.encode(observation),
        tuple(info["admissible_ids"][chosen]),
        reward,
        tokenizer.encode(nxt),
        terminated,
        next_info["admissible_ids"],
        f=f,
    )
    return collate([transition] * 4, np.arange(4), np.ones(4, dtype=np.float32))


def test_vas_term_moves_q_toward_f_and_vanishes_where_f_is_unknown():
    env = HouseholdEnv("setup-table")
    tokenizer = Tokenizer(env.vocabulary_words())
    # no warm-up: 15 updates at full rate
    with_f = _learner(env, tokenizer, vas_lambda=5.0, lr=3e-3, target_sync_every=1000,
                      lr_warmup_updates=0)
    without = _learner(env, tokenizer, vas_lambda=5.0, lr=3e-3, target_sync_every=1000,
                       lr_warmup_updates=0)
    plain = _learner(env, tokenizer, vas_lambda=0.0, lr=3e-3, target_sync_every=1000,
                     lr_warmup_updates=0)
    high = _batch_with_f(env, tokenizer, 0.95)
    unknown = _batch_with_f(env, tokenizer, float("nan"))

    @torch.no_grad()
    def q(learner):
        heads = learner.online(high.obs_tokens, high.obs_lengths)
        return float(action_values(heads, high.obs_index, high.actions, learner.arity)[0])

    start = q(with_f)
    for _ in range(15):
        with_f.update(high)
        without.update(unknown)
        plain.update(unknown)
    assert q(with_f) > start + 0.2  # pulled toward f = 0.95
    for a, b in zip(without.online.parameters(), plain.online.parameters(), strict=True):
        assert torch.equal(a, b)  # f unknown: exactly TDQN's update


def test_collect_with_the_agents_own_choice_skips_known_observations():
    env = HouseholdEnv("setup-table")
    first, _ = collect(env, 12, np.random.default_rng(0), OracleCritic(), epsilon=0.5)
    known = {s.query.observation for s in first}
    calls = []

    def always_first(observation, info, values):
        calls.append(observation)
        return 0

    more, values = collect(env, 8, np.random.default_rng(1), OracleCritic(), epsilon=0.0,
                           greedy=always_first, known=known)
    assert len(more) == len(values) == 8 and calls  # the agent chose every action
    assert not known & {s.query.observation for s in more}
    for sample, f in zip(more, values, strict=True):
        assert len(f) == len(sample.admissible_ids)


def test_vis_rounds_grow_d_init_with_the_pretrained_agents_states(tmp_path, tiny):
    from vias.train.loop import Trainer

    config = tiny(method="tdqn-vis", steps=0)
    config.shaping.vis_rounds, config.shaping.vis_round_observations = 3, 10
    trainer = Trainer(config, tmp_path / "vis", quiet=True)
    trainer.run()
    assert len(trainer.init_buffer) == config.shaping.vis_observations + 2 * 10
    assert trainer.vis_summary["vis_rounds"] == 3
    assert trainer.vis_summary["vis_observations"] == len(trainer.init_buffer)
    with pytest.raises(ValueError, match="vis_round_epsilon"):
        tiny(shaping=type(config.shaping)(vis_round_epsilon=1.5)).validate()


def test_a_rounds_collector_computes_each_states_choice_once(tmp_path, tiny):
    from vias.train.loop import Trainer

    trainer = Trainer(tiny(method="tdqn-vis", steps=0), tmp_path / "vis", quiet=True)
    env = HouseholdEnv("prepare-food")
    calls = []
    q_values = trainer.learner.q_values
    trainer.learner.q_values = lambda tokens, ids: calls.append(1) or q_values(tokens, ids)
    greedy = trainer._round_greedy()
    observation, info = env.reset(seed=0)
    states, choices = [], []
    for _ in range(30):  # always the first action: the walk comes back to states it knows
        states.append((observation, info["admissible_ids"].tobytes()))
        choices.append(greedy(observation, info, None))
        tokens = trainer.tokenizer.encode(observation)
        assert choices[-1] == int(np.argmax(q_values([tokens], [info["admissible_ids"]])[0]))
        observation, _, terminated, truncated, info = env.step(info["admissible"][0])
        if terminated or truncated:
            observation, info = env.reset(seed=0)
    assert len(set(states)) < len(states)
    assert len(calls) == len(set(states))
    observation, info = env.reset(seed=0)
    trainer._round_greedy()(observation, info, None)  # a new round (new weights) asks again
    assert len(calls) == len(set(states)) + 1


def test_the_critics_bellman_residual_tells_returns_from_rankings():
    from vias.methods.vis import critic_consistency

    env = HouseholdEnv("prepare-food")
    steps = []
    samples, values = collect(env, 60, np.random.default_rng(3), OracleCritic(), epsilon=0.5,
                              steps=steps)
    answers = {s.query.observation: v for s, v in zip(samples, values, strict=True)}
    assert critic_consistency(steps, answers, 0.9) < 0.03  # texts that hide a difference
    noisy = OracleCritic(sigma=0.1)
    noisy_answers = {o: noisy.score([s.query])[0] for o, s in
                     ((s.query.observation, s) for s in samples)}
    assert 0.05 < critic_consistency(steps, noisy_answers, 0.9) < 0.2
    # values that only rank the actions of a state: best 0.95, the rest 0.05
    ranking = {o: np.where(v >= v.max(), 0.95, 0.05) for o, v in answers.items()}
    assert critic_consistency(steps, ranking, 0.9) > 0.3
    assert np.isnan(critic_consistency([], answers, 0.9))


def test_a_critic_whose_values_are_not_returns_is_trusted_less(tmp_path, tiny):
    from vias.train.loop import Trainer

    trust = {}
    for critic in ("oracle", "oracle:0.3"):
        trainer = Trainer(tiny(method="tdqn-vis", critic=critic, steps=0), tmp_path / critic,
                          quiet=True)
        trainer.run()
        trust[critic] = trainer.vis_summary["critic_trust"]
    assert trust["oracle"] == pytest.approx(1.0)  # its residual is (about) 0
    assert 0 < trust["oracle:0.3"] < 0.5
    constant = tiny(method="tdqn-vis", critic="oracle:0.3", steps=0)
    constant.agent.critic_trust = "constant"
    trainer = Trainer(constant, tmp_path / "constant", quiet=True)
    trainer.run()
    assert trainer.vis_summary["critic_trust"] == 1.0


@pytest.mark.parametrize("kind", ["consistency", "consistency-init", "evidence"])
def test_consistency_init_fades_d_init_and_keeps_vas_whole(tmp_path, tiny, kind):
    from vias.train.loop import Trainer

    config = tiny(method="tdqn-vias", critic="oracle:0.3", steps=120)
    config.agent.critic_trust = kind
    trainer = Trainer(config, tmp_path, quiet=True)
    seen = _record_updates(trainer, with_init=False)
    trainer.run()
    trust = trainer.vis_summary["critic_trust"]
    assert 0 < trust < 0.5 and seen
    # a noisy planner ranks with the returns: the evidence keeps VAS whole
    expected_vas = trust if kind == "consistency" else 1.0
    assert set(seen) == {(trust, expected_vas)}
    assert trainer.vis_summary["critic_vas_trust"] == expected_vas


def test_vis_trust_shrinks_the_fit_towards_the_fresh_value_by_the_critics_trust(tmp_path, tiny):
    from vias.train.loop import Trainer

    trainers = {}
    for trusted in (False, True):
        config = tiny(method="tdqn-vis", critic="oracle:0.3", steps=0)
        config.shaping.vis_trust = trusted
        trainers[trusted] = Trainer(config, tmp_path / str(trusted), quiet=True)
        trainers[trusted].run()
    plain, shrunk = trainers[False], trainers[True]
    summary = shrunk.vis_summary
    trust, prior = summary["vis_value_trust"], summary["vis_prior"]
    # the fit averages the critic's noise away: its values are more nearly returns than the
    # answers, and trusted more than the critic's terms in training
    assert summary["vis_fitted_consistency"] < summary["critic_consistency"]
    assert trust == pytest.approx(consistency_trust(summary["vis_fitted_consistency"], 0.1))
    assert summary["critic_trust"] < trust < 1
    assert "vis_prior" not in plain.vis_summary
    buffer = shrunk.init_buffer
    assert (buffer.prior, buffer.trust) == (prior, trust)
    # the same fit (the same collection, the same updates), then shrunk: every value of every
    # D_init observation moves to prior + trust (v - prior), and no ranking changes
    rows = slice(0, len(buffer))
    q_plain = plain.learner.q_values(buffer.obs[rows], buffer.actions[rows])
    q_shrunk = shrunk.learner.q_values(buffer.obs[rows], buffer.actions[rows])
    for a, b in zip(q_plain, q_shrunk, strict=True):
        np.testing.assert_allclose(b, prior + trust * (a - prior), atol=1e-5)
        assert np.argmax(a) == np.argmax(b)
    np.testing.assert_allclose(buffer.batch(np.arange(len(buffer))).f.numpy(),
                               prior + trust * (plain.init_buffer.batch(
                                   np.arange(len(buffer))).f.numpy() - prior), atol=1e-6)


def test_vis_prior_critic_shrinks_the_same_fit_towards_the_critics_mean_answer(tmp_path, tiny):
    """The same collection and fit as the default prior; only the value shrunk towards
    differs: the mean of D_init's answers, so an untrusted fit keeps the answers' level."""
    from vias.train.loop import Trainer

    trainers = {}
    for prior_kind in ("network", "critic"):
        config = tiny(method="tdqn-vis", critic="oracle:0.3", steps=0)
        config.shaping.vis_prior = prior_kind
        trainers[prior_kind] = Trainer(config, tmp_path / prior_kind, quiet=True)
        trainers[prior_kind].run()
    network, critic = trainers["network"], trainers["critic"]
    buffer = critic.init_buffer
    answers = np.concatenate(buffer.values)
    assert critic.vis_summary["vis_prior"] == pytest.approx(answers.mean())
    assert critic.vis_summary["vis_prior"] != pytest.approx(network.vis_summary["vis_prior"])
    trust = critic.vis_summary["vis_value_trust"]
    assert trust == pytest.approx(network.vis_summary["vis_value_trust"])
    assert (buffer.prior, buffer.trust) == (critic.vis_summary["vis_prior"], trust)
    rows = slice(0, len(buffer))
    # both runs fitted the same values v, then one shrank them to p + trust (v - p) with its p
    unshrunk = {}
    for kind, trainer in trainers.items():
        p = trainer.vis_summary["vis_prior"]
        q = trainer.learner.q_values(buffer.obs[rows], buffer.actions[rows])
        unshrunk[kind] = [p + (values - p) / trust for values in q]
    for a, b in zip(unshrunk["network"], unshrunk["critic"], strict=True):
        np.testing.assert_allclose(a, b, atol=1e-4)
    fitted_mean = np.mean(np.concatenate(
        critic.learner.q_values(buffer.obs[rows], buffer.actions[rows])))
    assert abs(fitted_mean - answers.mean()) < abs(fitted_mean - network.vis_summary["vis_prior"])


def test_vis_prior_is_checked_and_enters_the_vis_share_key(tiny):
    from vias.train.vis_share import vis_key

    config = tiny(method="tdqn-vis", critic="oracle:0.3")
    assert config.shaping.vis_prior == "critic"  # the default
    critic_key = vis_key(config)
    config.shaping.vis_prior = "network"
    assert vis_key(config) != critic_key
    config.shaping.vis_prior = "zero"
    with pytest.raises(ValueError, match="vis_prior must be one of network, critic"):
        config.shaping.validate()


def test_vis_averaging_ends_vis_with_the_average_of_its_weights(tmp_path, tiny):
    """tau 1 averages nothing: the same run as without it, bit for bit; a smaller tau ends
    VIS elsewhere, the same collection and fit but averaged weights."""
    from vias.train.loop import Trainer

    trainers = {}
    for tau in (0.0, 1.0, 0.05):
        config = tiny(method="tdqn-vis", critic="oracle", steps=0)
        config.shaping.vis_averaging = tau
        trainers[tau] = Trainer(config, tmp_path / str(tau), quiet=True)
        trainers[tau].run()

    def weights(trainer):
        return [p.detach() for p in trainer.learner.online.parameters()]

    for a, b in zip(weights(trainers[0.0]), weights(trainers[1.0]), strict=True):
        assert torch.equal(a, b)
    timing = {"wall_time": 0, "cpu_seconds": 0}
    assert trainers[0.0].rows[0] | timing == trainers[1.0].rows[0] | timing
    assert not all(torch.equal(a, b) for a, b in zip(weights(trainers[0.0]),
                                                     weights(trainers[0.05]), strict=True))
    averaged, plain = trainers[0.05].init_buffer.obs, trainers[0.0].init_buffer.obs
    assert len(averaged) == len(plain)  # the same D_init: the collectors did not change
    assert all(np.array_equal(a, b) for a, b in zip(averaged, plain, strict=True))
    wrong = tiny(method="tdqn-vis")
    wrong.shaping.vis_averaging = 1.5
    with pytest.raises(ValueError, match="vis_averaging"):
        wrong.validate()


class ChainEnv:
    """A small text env: a chain of ``size`` rooms, walk forward or back; nothing else."""

    goal_text, domain = "reach the end", "household"
    admissible_texts = ("forward", "back")
    admissible_ids = np.array([[0, 1, 0], [0, 2, 0]])

    def __init__(self, size: int = 5):
        self.size, self.room = size, 0

    def oracle_context(self):
        return None

    def _observe(self):
        observation = f"Goal: reach the end. Obs: room {self.room}."
        return observation, {"admissible": list(self.admissible_texts)}

    def reset(self, seed=None, options=None):
        self.room = 0
        return self._observe()

    def step(self, action):
        self.room = min(self.room + 1, self.size - 1) if action == "forward" else \
            max(self.room - 1, 0)
        return (*self._observe()[:1], 0.0, False, False, self._observe()[1])


def test_collection_stops_when_a_window_of_steps_brought_nothing_new():
    env = ChainEnv(5)
    steps = []
    samples, _ = collect(env, 100, np.random.default_rng(0), steps=steps, patience=40)
    assert len(samples) == 5  # every room
    last_new = [s.observation for s in steps].index(samples[-1].query.observation)
    assert len(steps) == last_new + 1 + 40  # then 40 steps without anything new
    steps = []
    collect(env, 100, np.random.default_rng(0), steps=steps)
    assert len(steps) == 50 * 100  # without patience: the whole step budget


def test_vis_stops_when_the_held_out_loss_stops_falling():
    from vias.methods.vis import StopRule

    env = HouseholdEnv("setup-table")
    tokenizer = Tokenizer(env.vocabulary_words())
    samples, values = collect(env, 40, np.random.default_rng(0), OracleCritic(), epsilon=0.5)
    buffer = init_buffer(tokenizer, samples, values)
    learner = _learner(env, tokenizer, lr=3e-3)
    stop = StopRule(patience=40, holdout=0.2, check_every=5)
    train_rows, held = stop.split(len(buffer))
    assert len(held) == 8 and not set(train_rows) & set(held)
    held_tokens = {buffer.obs[r].tobytes() for r in held}
    trained_on = []
    step = learner.pretrain_step

    def spy(init, averaging=0.0):
        trained_on.extend(bytes(t[:n].numpy().tobytes()) for t, n in
                          zip(init.obs_tokens, init.obs_lengths, strict=True))
        return step(init, averaging)

    learner.pretrain_step = spy
    before = learner.init_loss(buffer.batch(held))
    summary = pretrain(learner, buffer, 3000, 8, np.random.default_rng(1), stop=stop)
    assert summary["vis_updates_run"] < 3000  # stopped before the cap
    assert summary["vis_updates_run"] == len(trained_on) / 8
    assert not held_tokens & set(trained_on)  # the held-out slice is never trained on
    assert learner.init_loss(buffer.batch(held)) < before


def test_a_run_records_the_vis_updates_it_took(tmp_path, tiny):
    from vias.train.loop import Trainer

    config = tiny(method="tdqn-vis", steps=0)
    trainer = Trainer(config, tmp_path / "all", quiet=True)
    trainer.run()
    shaping = config.shaping
    per_round = round(shaping.vis_updates * shaping.vis_round_observations
                      / shaping.vis_observations)
    assert trainer.vis_summary["vis_updates_run"] == shaping.vis_updates + \
        (shaping.vis_rounds - 1) * per_round
    config = tiny(method="tdqn-vis", steps=0)
    config.shaping.vis_updates, config.shaping.vis_patience = 4000, 20
    config.shaping.vis_check_every = 5
    trainer = Trainer(config, tmp_path / "early", quiet=True)
    trainer.run()
    assert trainer.vis_summary["vis_updates_run"] < 4000 * (1 + 2 * 10 / 30)


def test_vis_stop_with_a_minimum_improvement_ends_a_slow_plateau():
    from vias.methods.vis import StopRule

    env = HouseholdEnv("setup-table")
    tokenizer = Tokenizer(env.vocabulary_words())
    samples, values = collect(env, 20, np.random.default_rng(0), OracleCritic(), epsilon=0.5)
    buffer = init_buffer(tokenizer, samples, values)

    class Plateau:  # a held-out loss that keeps falling by 0.5% a check: new bests by a hair
        def __init__(self):
            self.loss, self.updates = 1.0, 0

        def init_loss(self, batch):
            self.loss *= 0.995
            return self.loss

        def pretrain_step(self, batch, averaging=0.0):
            self.updates += 1
            return {"vis_loss": self.loss}

        def sync_target(self):
            pass

    strict = pretrain(Plateau(), buffer, 500, 4, np.random.default_rng(1),
                      stop=StopRule(patience=20, holdout=0.2, check_every=5))
    assert strict["vis_updates_run"] == 500  # never stops: every check is a new best
    learner = Plateau()
    lenient = pretrain(learner, buffer, 500, 4, np.random.default_rng(1),
                       stop=StopRule(patience=20, holdout=0.2, check_every=5,
                                     min_improvement=0.02))
    # 0.5% a check: the best moves every 5th check (2.5% >= 2%), i.e. every 25 updates > 20
    assert lenient["vis_updates_run"] == 20 and learner.updates == 20


class _AntiOracle(OracleCritic):
    """The planner's values turned upside down: a critic whose ranking harms."""

    def score(self, queries):
        return [1.0 - values for values in super().score(queries)]


def test_the_agreement_trust_keeps_a_critic_that_helps_and_turns_down_one_that_harms(
        tmp_path, tiny):
    from vias.train.folder import RunFolder
    from vias.train.loop import Trainer

    weights, agreements = {}, {}
    for name, critic in (("oracle", OracleCritic()), ("anti", _AntiOracle())):
        config = tiny(method="tdqn-vias", critic="oracle", steps=240, eval_every=80)
        config.agent.critic_trust = "agreement"
        config.shaping.vis_trust_measure = "agreement"
        # a random collector long enough to succeed now and then, whatever the critic says
        config.shaping.vis_epsilon, config.shaping.vis_observations = 1.0, 200
        trainer = Trainer(config, tmp_path / name, quiet=True, critic=critic)
        trainer.run()
        rows = RunFolder(tmp_path / name).read_metrics()
        weights[name] = [float(row["critic_weight"]) for row in rows]
        agreements[name] = trainer.vis_summary["critic_agreement"]
        # VIS's shrink used the same weight as the training terms at step 0
        assert trainer.vis_summary["vis_value_trust"] == pytest.approx(weights[name][0])
        assert len(trainer.agreement) > trainer.vis_summary["critic_agreement_pairs"]
    assert agreements["oracle"] > 0.2 > -0.2 > agreements["anti"]
    assert set(weights["oracle"]) == {1.0}
    assert max(weights["anti"]) < 0.5


def test_agreement_is_off_the_default_and_reported_beside_the_weight(tmp_path, tiny):
    from vias.train.folder import RunFolder
    from vias.train.loop import train

    train(tiny(method="tdqn-vias", critic="oracle:0.3", steps=80), tmp_path / "run", quiet=True)
    rows = RunFolder(tmp_path / "run").read_metrics()
    assert all(row["critic_agreement"] == "" for row in rows)  # renewed only when it weighs
    assert 0 < float(rows[-1]["critic_weight"]) < 0.5  # the default trust: the residual's
    assert float(rows[-1]["vas_weight"]) == 1.0  # a noisy planner's ranking does not harm


def test_the_evidence_trust_keeps_a_helpful_critics_vas_and_turns_down_a_harmful_one(
        tmp_path, tiny):
    """The default: VAS's lambda follows the critic's agreement with VIS's returns, Eq. 3's
    term on D_init its residual; the weights are recorded at every evaluation."""
    from vias.train.folder import RunFolder
    from vias.train.loop import Trainer

    summaries, rows = {}, {}
    for name, critic in (("oracle", OracleCritic()), ("anti", _AntiOracle())):
        config = tiny(method="tdqn-vias", critic="oracle", steps=160, eval_every=80)
        assert config.agent.critic_trust == "evidence"
        config.shaping.vis_epsilon, config.shaping.vis_observations = 1.0, 200
        trainer = Trainer(config, tmp_path / name, quiet=True, critic=critic)
        trainer.run()
        summaries[name] = trainer.vis_summary
        rows[name] = RunFolder(tmp_path / name).read_metrics()
    oracle, anti = summaries["oracle"], summaries["anti"]
    assert oracle["critic_vas_trust"] == 1.0 and anti["critic_vas_trust"] < 0.5
    for summary in (oracle, anti):
        assert summary["critic_trust"] == pytest.approx(
            consistency_trust(summary["critic_consistency"], 0.1))
        assert summary["critic_vas_trust"] == pytest.approx(
            agreement_weight(summary["critic_agreement"], 0.2))
    for name, summary in summaries.items():  # measured once: the same weights at every row
        for column, weight in (("vas_weight", "critic_vas_trust"),
                               ("critic_weight", "critic_trust")):
            recorded = [float(row[column]) for row in rows[name]]
            assert recorded == pytest.approx([summary[weight]] * len(recorded), rel=1e-5)


def test_ranked_share_counts_the_observations_whose_answers_differ():
    nan = np.nan
    values = [
        np.array([0.3, 0.3, 0.3]),  # tied
        np.array([0.1, 0.4, 0.4]),  # ranked
        np.array([0.2, nan, 0.2]),  # tied, one unanswered
        np.array([0.9, nan]),  # one answer, nothing to rank: not counted
        np.array([nan, 0.5, 0.6]),  # ranked among the answered
    ]
    assert ranked_share(values) == pytest.approx(2 / 4)
    assert ranked_share([np.array([0.25, 0.25]), np.array([0.25] * 4)]) == 0.0
    assert np.isnan(ranked_share([np.array([0.5]), np.array([nan, nan])]))


@pytest.mark.parametrize("kind", ["evidence", "consistency"])
def test_a_critic_that_ranks_nothing_gets_no_weight_on_d_init_under_evidence(
        tmp_path, tiny, kind):
    """constant:C looks like returns to the Bellman residual (off by (1 - gamma) C), but with
    every answer of a state tied Eq. 3 would only hold Q at one level against TD: the
    evidence trust gives its D_init term 0 and keeps its VAS term whole."""
    from vias.train.loop import Trainer

    config = tiny(method="tdqn-vias", critic="constant:0.25", steps=120)
    config.agent.critic_trust = kind
    trainer = Trainer(config, tmp_path, quiet=True)
    seen = _record_updates(trainer)
    trainer.run()
    summary = trainer.vis_summary
    assert summary["critic_ranked_share"] == 0.0
    residual_trust = consistency_trust(summary["critic_consistency"], 0.1)
    assert residual_trust > 0.5  # the residual alone would trust it
    if kind == "evidence":
        assert summary["critic_trust"] == 0.0 and summary["critic_vas_trust"] == 1.0
        assert seen and set(seen) == {(True, 0.0, 1.0)}  # D_init is never sampled
    else:  # the consistency trust, kept as it was for the grids that ran on it
        assert summary["critic_trust"] == pytest.approx(residual_trust)
        assert seen and all(not no_init for no_init, _, _ in seen)


def test_a_critic_that_ranks_keeps_its_residual_weight_under_evidence(tmp_path, tiny):
    from vias.train.loop import Trainer

    trainer = Trainer(tiny(method="tdqn-vis", critic="oracle:0.3", steps=0), tmp_path,
                      quiet=True)
    trainer.run()
    summary = trainer.vis_summary
    assert summary["critic_ranked_share"] > 0.5
    assert summary["critic_trust"] == pytest.approx(
        consistency_trust(summary["critic_consistency"], 0.1))


def test_without_vis_the_evidence_trust_leaves_vas_whole(tmp_path, tiny):
    from vias.train.folder import RunFolder
    from vias.train.loop import Trainer

    trainer = Trainer(tiny(method="tdqn-vas", critic="oracle:0.3", steps=80, eval_every=40),
                      tmp_path, quiet=True, critic=_AntiOracle())
    seen = _record_updates(trainer, with_init=False)
    trainer.run()
    assert seen and set(seen) == {(1.0, 1.0)}  # nothing was measured, so nothing fades
    assert {float(row["vas_weight"]) for row in RunFolder(tmp_path).read_metrics()} == {1.0}


def test_with_a_critic_that_ranks_with_the_returns_evidence_trains_as_consistency_init(
        tmp_path, tiny):
    """An agreement >= 0 keeps VAS whole: the evidence trust is then consistency-init, run
    for run, so runs of one stand for the other."""
    from vias.train.folder import NONDETERMINISTIC_COLUMNS, RunFolder

    rows = {}
    for kind in ("evidence", "consistency-init"):
        config = tiny(method="tdqn-vias", critic="oracle:0.1", steps=120, eval_every=40)
        config.agent.critic_trust = kind
        config.shaping.vis_epsilon, config.shaping.vis_observations = 1.0, 200  # some returns
        train(config, tmp_path / kind, quiet=True)
        saved = json.loads((tmp_path / kind / "result.json").read_text())["vis"]
        assert saved["critic_agreement"] >= 0 and saved["critic_vas_trust"] == 1.0
        rows[kind] = [{k: v for k, v in row.items() if k not in NONDETERMINISTIC_COLUMNS}
                      for row in RunFolder(tmp_path / kind).read_metrics()]
    assert rows["evidence"] == rows["consistency-init"]


def _record_updates(trainer, with_init: bool = True) -> list[tuple]:
    """Record the weights of every learner update of ``trainer``'s run: (whether no D_init
    sample came, the D_init factor, VAS's factor), or the two factors alone."""
    seen: list[tuple] = []
    update = trainer.learner.update

    def recording(batch, init=None, trust=1.0, pairs=None, vas_trust=None):
        factors = (trust, vas_trust)
        seen.append((init is None, *factors) if with_init else factors)
        return update(batch, init, trust, pairs, vas_trust)

    trainer.learner.update = recording
    return seen
