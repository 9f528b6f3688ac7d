"""TDQNLearner: targets end to end, VAS / VIS effects, target sync, exact checkpoint resume."""

from __future__ import annotations

import copy
import io
import math

import numpy as np
import pytest
import torch
from agent_testlib import (
    ARITY,
    N_OBJECTS,
    N_TEMPLATES,
    VOCAB,
    random_admissible,
    random_obs,
    random_transition,
)

from vias.agent import AgentConfig, PrioritizedReplay, TDQNLearner, Transition, collate, losses
from vias.agent.learner import CriticPairWeights
from vias.agent.network import action_values, head_values
from vias.agent.replay.init_buffer import InitBuffer

# VAS on the taken action's f: the transitions of these tests carry f, not f_admissible.
# The mechanics of single updates: no warm-up, the greedy policy on the online weights (the
# tests of those two options set them).
SMALL = dict(embedding_dim=8, hidden_size=16, num_threads=1, vas_actions="taken",
             lr_warmup_updates=0, policy_averaging=0.0)


def learner(seed=0, **kw) -> TDQNLearner:
    return TDQNLearner(AgentConfig(**{**SMALL, **kw}), VOCAB, N_TEMPLATES, N_OBJECTS, ARITY, seed)


def random_batch(seed, n=16, **kw):
    rng = np.random.default_rng(seed)
    return collate([random_transition(rng, **kw) for _ in range(n)], np.arange(n))


def q_of(lrn: TDQNLearner, batch) -> torch.Tensor:
    with torch.no_grad():
        heads = lrn.online(batch.obs_tokens, batch.obs_lengths)
        return action_values(heads, batch.obs_index, batch.actions, lrn.arity)


def params(module):
    return [p.detach().clone() for p in module.parameters()]


def set_constant_target(lrn: TDQNLearner, template, obj):
    """Target heads that ignore the observation: weights 0, biases given."""
    with torch.no_grad():
        for head, bias in (
            (lrn.target.template_head, template),
            (lrn.target.arg0_head, obj),
            (lrn.target.arg1_head, obj),
        ):
            head.weight.zero_()
            head.bias.copy_(torch.tensor(bias))


def one_step(obs, action, reward, terminated, next_adm, f=math.nan):
    return Transition(
        np.array(obs), action, reward, np.array([3, 4]), terminated, np.array(next_adm), f=f
    )


def test_update_targets_terminated_truncated_and_admissible_max():
    lrn = learner(gamma=0.5)
    template = [0.0, 0.0, 0.6, 100.0, 0.0]  # template 3 is huge but never admissible below
    obj = [0.0, 0.2, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 50.0]
    set_constant_target(lrn, template, obj)
    adm = [[2, 0, 0], [0, 1, 0], [1, 2, 2], [4, 2, 1]]  # Q: 0.6, 0.1, 0.8/3, 0.2
    ts = [
        one_step([5, 6], (0, 1, 0), 1.0, True, adm),  # terminal: y = r
        one_step([5, 6], (0, 1, 0), 0.0, False, adm),  # truncated or not: bootstrap
        one_step([7], (2, 0, 0), 0.5, False, [[0, 8, 0], [2, 0, 0]]),
    ]  # (0 + 50)/2 = 25
    batch = collate(ts, np.arange(3))
    q = q_of(lrn, batch)
    stats = lrn.update(batch)
    y = torch.tensor([1.0, 0.5 * 0.6, 0.5 + 0.5 * 25.0])
    np.testing.assert_allclose(stats["td_errors"], (y - q).abs().numpy(), rtol=1e-5, atol=1e-6)
    assert stats["td_errors"].shape == (3,)


def test_vas_pulls_q_toward_f():
    # r = 0 and terminal: TD alone pulls Q to 0; the VAS term pulls it toward f = 0.8
    ts = [
        one_step([5, 6, 7], (1, 2, 3), 0.0, True, [[2, 0, 0]], f=0.8),
        one_step([9, 3], (0, 4, 0), 0.0, True, [[2, 0, 0]], f=0.8),
    ]
    batch = collate(ts, np.arange(2))
    with_vas, without = learner(vas_lambda=10.0, lr=1e-2), learner(vas_lambda=0.0, lr=1e-2)
    start = q_of(with_vas, batch)
    for _ in range(60):
        with_vas.update(batch)
        without.update(batch)
    q_vas, q_plain = q_of(with_vas, batch), q_of(without, batch)
    assert torch.all((q_vas - 0.8).abs() < (start - 0.8).abs())
    assert torch.all(q_vas > 0.6)  # optimum lambda f / (1 + lambda) = 0.727 per head
    assert torch.all(q_plain.abs() < 0.1)


@pytest.mark.parametrize("replay_weights", [False, True])
def test_vas_contributes_exactly_nothing_where_f_is_nan(replay_weights):
    batch = random_batch(3, f=math.nan)
    if replay_weights:
        batch.weights = torch.linspace(0.2, 1.0, len(batch))
    a, b = learner(vas_lambda=7.0), learner(vas_lambda=0.0)
    sa, sb = a.update(batch), b.update(batch)
    assert sa["loss"] == sb["loss"] and sa["vas_loss"] == 0.0 and sa["vas_fraction"] == 0.0
    for pa, pb in zip(params(a.online), params(b.online), strict=True):
        assert torch.equal(pa, pb)


def test_vas_with_some_f_known_changes_only_through_those_rows():
    batch = random_batch(4)
    known = ~batch.f.isnan()
    assert 0 < known.sum() < len(batch)
    a, b = learner(vas_lambda=3.0), learner(vas_lambda=0.0)
    sa, sb = a.update(batch), b.update(batch)
    assert sa["td_loss"] == pytest.approx(sb["td_loss"], rel=1e-6)
    assert sa["loss"] > sb["loss"]
    assert sa["vas_fraction"] == pytest.approx(known.float().mean().item())


def _init_buffer(rng):
    buffer = InitBuffer()
    for _ in range(4):
        adm = random_admissible(rng, 3)
        buffer.add(random_obs(rng), adm, rng.random(3))
    return buffer


def test_vis_pretraining_lowers_squared_error():
    rng = np.random.default_rng(5)
    init = _init_buffer(rng).batch(np.arange(4))
    lrn = learner(lr=1e-2)
    first = lrn.pretrain_step(init)["vis_loss"]
    for _ in range(80):
        last = lrn.pretrain_step(init)["vis_loss"]
    assert last < 0.05 * first
    init.f[0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        lrn.pretrain_step(init)
    before = params(lrn.target)
    lrn.sync_target()
    assert not all(torch.equal(x, y) for x, y in zip(before, params(lrn.target), strict=True))


@pytest.mark.parametrize("heads", ["conditioned", "independent"])
def test_shrinking_the_values_moves_every_q_towards_the_prior_and_keeps_each_ranking(heads):
    lrn = learner(heads=heads, lr=1e-2, mentions=False)
    init = _init_buffer(np.random.default_rng(5)).batch(np.arange(4))
    for _ in range(20):
        lrn.pretrain_step(init)
    batch = random_batch(7, n=24)
    before = q_of(lrn, batch)
    lrn.shrink_values(prior=0.3, trust=0.25)
    after = q_of(lrn, batch)
    torch.testing.assert_close(after, 0.3 + 0.25 * (before - 0.3), atol=1e-5, rtol=1e-5)
    assert torch.equal(torch.argsort(after), torch.argsort(before))
    for online, target in zip(params(lrn.online), params(lrn.target), strict=True):
        assert torch.equal(online, target)
    lrn.shrink_values(prior=0.3, trust=0.0)
    torch.testing.assert_close(q_of(lrn, batch), torch.full_like(after, 0.3))
    with pytest.raises(ValueError, match="trust"):
        lrn.shrink_values(prior=0.0, trust=1.5)


@pytest.mark.parametrize("policy_averaging", [0.0, 0.01])
def test_the_iterate_average_of_vis_is_the_mean_then_the_polyak_average_of_the_weights(
        policy_averaging):
    init = _init_buffer(np.random.default_rng(5)).batch(np.arange(4))
    lrn = learner(lr=1e-2, policy_averaging=policy_averaging)
    tau, steps = 0.2, []
    for k in range(1, 8):
        lrn.pretrain_step(init, averaging=tau)
        steps.append([p.numpy().astype(np.float64) for p in params(lrn.online)])
        if k == 5:  # the first 1 / tau steps: their plain mean
            mean = [np.mean(layer, axis=0) for layer in zip(*steps, strict=True)]
            for got, want in zip(params(lrn.iterate_average), mean, strict=True):
                np.testing.assert_allclose(got.numpy(), want, rtol=1e-5, atol=1e-6)
    expected = steps[0]  # a_1 = w_1, a_k = a_(k-1) + max(tau, 1 / k) (w_k - a_(k-1))
    for k, weights in enumerate(steps[1:], start=2):
        rate = max(tau, 1 / k)
        expected = [a + rate * (w - a) for a, w in zip(expected, weights, strict=True)]
    for got, want in zip(params(lrn.iterate_average), expected, strict=True):
        np.testing.assert_allclose(got.numpy(), want, rtol=1e-5, atol=1e-6)
    last = params(lrn.online)
    assert not all(torch.equal(a, w) for a, w in zip(params(lrn.iterate_average), last,
                                                     strict=True))
    average = params(lrn.iterate_average)
    lrn.finish_pretraining()
    assert lrn.iterate_average is None
    networks = [lrn.online, lrn.target] + ([lrn.averaged] if policy_averaging else [])
    for network in networks:  # training, its target and the greedy policy start from it
        for got, want in zip(params(network), average, strict=True):
            assert torch.equal(got, want)


def test_without_averaging_vis_ends_with_its_last_weights():
    init = _init_buffer(np.random.default_rng(5)).batch(np.arange(4))
    lrn = learner(lr=1e-2)
    for _ in range(3):
        lrn.pretrain_step(init)
    assert lrn.iterate_average is None
    last = params(lrn.online)
    lrn.finish_pretraining()
    for network in (lrn.online, lrn.target):
        for got, want in zip(params(network), last, strict=True):
            assert torch.equal(got, want)


def test_target_synced_every_c_updates():
    lrn = learner(target_sync_every=3)
    batch = random_batch(6)
    start = params(lrn.target)
    for i in range(1, 7):
        lrn.update(batch)
        same_as_online = all(
            torch.equal(x, y) for x, y in zip(params(lrn.online), params(lrn.target), strict=True)
        )
        assert same_as_online == (i % 3 == 0)
        if i < 3:
            assert all(torch.equal(x, y) for x, y in zip(start, params(lrn.target), strict=True))


def test_validity_loss_option_trains_admissible_templates_up():
    lrn = learner(validity_loss_weight=1.0, lr=1e-2, vas_lambda=0.0, heads="independent",
                  lr_warmup_updates=0)
    batch = random_batch(8, n=8)
    for _ in range(40):
        stats = lrn.update(batch)
    assert stats["validity_loss"] > 0
    with torch.no_grad():
        t = lrn.online(batch.obs_tokens, batch.obs_lengths).template[batch.obs_index]
    adm = torch.zeros_like(t, dtype=torch.bool)
    adm[batch.adm_row, batch.adm_actions[:, 0]] = True
    assert t[adm].mean() > t[~adm].mean() + 1.0


@pytest.mark.parametrize("cache", [0, 1000])
def test_state_dict_round_trip_gives_bit_identical_updates(cache):
    rng = np.random.default_rng(8)
    cfg = dict(target_sync_every=3, target_cache_size=cache, validity_loss_weight=0.1,
               heads="independent")
    buf = PrioritizedReplay(40)
    for _ in range(40):
        buf.add(random_transition(rng))
    a = learner(seed=1, **cfg)
    sample_rng = np.random.default_rng(0)
    for _ in range(4):  # past one target sync, Adam state non-trivial
        batch = buf.sample(12, sample_rng)
        buf.update_priorities(batch.indices, a.update(batch)["td_errors"])
    blob = io.BytesIO()
    torch.save(copy.deepcopy(a.state_dict()), blob)
    blob.seek(0)
    b = learner(seed=99, **cfg)
    b.load_state_dict(torch.load(blob, weights_only=False))
    assert b._target_cache.keys() == a._target_cache.keys()  # the cache is state too
    batches = [buf.sample(12, sample_rng) for _ in range(5)]
    for batch in batches:
        sa, sb = a.update(batch), b.update(batch)
        assert {k: v for k, v in sa.items() if k != "td_errors"} == {
            k: v for k, v in sb.items() if k != "td_errors"
        }
        assert np.array_equal(sa["td_errors"], sb["td_errors"])
    for pa, pb in zip(
        params(a.online) + params(a.target), params(b.online) + params(b.target), strict=True
    ):
        assert torch.equal(pa, pb)
    assert a.n_updates == b.n_updates == 9


def test_target_cache_gives_the_same_targets():
    batch = random_batch(11)
    plain, cached = learner(target_cache_size=0), learner(target_cache_size=100)
    for _ in range(3):  # second and third update read the cache
        sp, sc = plain.update(batch), cached.update(batch)
        np.testing.assert_allclose(sp["td_errors"], sc["td_errors"], rtol=1e-5, atol=1e-6)
    assert len(cached._target_cache) == len(batch.next_keys)
    cached.sync_target()
    assert not cached._target_cache


def test_same_seed_same_init_and_global_rng_untouched():
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    a, b = learner(seed=4), learner(seed=4)
    assert torch.equal(torch.rand(3), expected)
    assert all(torch.equal(x, y) for x, y in zip(params(a.online), params(b.online), strict=True))


def test_q_values_for_policy():
    lrn = learner()
    rng = np.random.default_rng(0)
    t = random_transition(rng)
    (q,) = lrn.q_values([t.obs], [t.next_admissible])
    assert q.shape == (len(t.next_admissible),) and q.dtype == np.float64


def test_double_q_equals_dqn_while_online_and_target_agree_and_differs_after():
    batch = random_batch(6)
    dqn, double = learner(seed=3), learner(seed=3, double_q=True)
    first_dqn, first_double = dqn.update(batch), double.update(batch)
    assert first_double["td_loss"] == first_dqn["td_loss"]  # same networks pick the same a'
    for _ in range(30):  # the online network moves away from the (unsynced) target
        last_dqn, last_double = dqn.update(batch), double.update(batch)
    assert last_double["td_loss"] != last_dqn["td_loss"]
    assert math.isfinite(last_double["loss"])


def _with_critic_values(transitions, rng):
    """The transitions with a critic answer for every admissible action (some unknown)."""
    out = []
    for t in transitions:
        f = rng.random(len(t.admissible))
        f[rng.random(len(f)) < 0.3] = np.nan
        out.append(Transition(**{**t.to_dict(), "f_admissible": f}))
    return out


def test_vas_on_admissible_actions_is_the_mean_over_the_answered_ones():
    rng = np.random.default_rng(2)
    ts = _with_critic_values([random_transition(rng) for _ in range(8)], rng)
    batch = collate(ts, np.arange(8))
    lrn = learner(vas_actions="admissible", vas_lambda=1.0)
    with torch.no_grad():
        heads = lrn.online(batch.obs_tokens, batch.obs_lengths)
        q = action_values(heads, batch.obs_index[batch.adm_row], batch.adm_actions, lrn.arity)
    expected = []  # naive: a loop over transitions and their actions
    for i in range(8):
        rows = (batch.adm_row == i).numpy()
        f, qi = batch.adm_f.numpy()[rows], q.numpy()[rows]
        known = ~np.isnan(f)
        if known.any():
            expected.append(np.mean(0.5 * (f[known] - qi[known]) ** 2))
    stats = lrn.update(batch)
    assert stats["vas_loss"] == pytest.approx(float(np.mean(expected)), rel=1e-5)
    assert stats["vas_fraction"] == pytest.approx(len(expected) / 8)


def _vas_over_every_pair(lrn, heads, batch, pairs):
    """The admissible VAS term computed over every pair, answered or not (the reference)."""
    adm_q, adm_mask = head_values(heads, batch.obs_index[batch.adm_row], batch.adm_actions,
                                  lrn.arity)
    return losses.vas_loss_admissible(
        adm_q, adm_mask, batch.adm_f, batch.adm_row, len(batch), lrn.config.critic_fit,
        None if pairs is None else pairs.admissible)


@pytest.mark.parametrize("answered", ["some", "none"])
def test_vas_on_the_answered_pairs_alone_changes_no_bit(answered, monkeypatch):
    rng = np.random.default_rng(5)
    ts = [random_transition(rng) for _ in range(12)]
    if answered == "some":  # a third of the transitions asked, a few of their answers NaN
        ts = _with_critic_values(ts[:4], rng) + ts[4:]
    batch = collate(ts, np.arange(12))
    pairs = CriticPairWeights(admissible=torch.linspace(0.1, 1.0, len(batch.adm_row)),
                              taken=torch.ones(12))
    fast, reference = (learner(vas_actions="admissible", vas_lambda=2.0) for _ in range(2))
    monkeypatch.setattr(reference, "_vas_admissible",
                        lambda heads, b, p: _vas_over_every_pair(reference, heads, b, p))
    for _ in range(3):
        stats_fast, stats_reference = fast.update(batch, pairs=pairs), reference.update(
            batch, pairs=pairs)
        assert stats_fast.pop("td_errors").tolist() == stats_reference.pop("td_errors").tolist()
        assert stats_fast == stats_reference
    assert (stats_fast["vas_fraction"] > 0) == (answered == "some")
    for a, b in zip(params(fast.online), params(reference.online), strict=True):
        assert torch.equal(a, b)


def test_vas_on_admissible_actions_moves_the_actions_not_taken():
    rng = np.random.default_rng(3)
    base = random_transition(rng)
    adm = np.array([[0, 1, 0], [3, 2, 0], [1, 4, 5]])
    t = Transition(**{**base.to_dict(), "action": (0, 1, 0), "admissible": adm,
                      "f_admissible": [0.1, 0.9, 0.2], "terminated": True, "reward": 0.0})
    batch = collate([t] * 4, np.arange(4))
    taken, every = learner(lr=1e-2, vas_lambda=20.0), learner(
        lr=1e-2, vas_lambda=20.0, vas_actions="admissible"
    )

    def q_untaken(lrn):
        with torch.no_grad():
            heads = lrn.online(batch.obs_tokens[:1], batch.obs_lengths[:1])
            return float(action_values(heads, torch.tensor([0]), torch.tensor(adm[1:2]),
                                       lrn.arity)[0])

    start = q_untaken(every)
    for _ in range(40):
        taken.update(batch)
        every.update(batch)
    assert q_untaken(every) > start + 0.3  # "grab" (not taken) pulled toward its f = 0.9
    assert abs(q_untaken(every) - 0.9) < abs(q_untaken(taken) - 0.9)


def test_trust_scales_the_critics_terms():
    rng = np.random.default_rng(8)
    batch = random_batch(9, f=0.7)
    init = _init_buffer(rng).batch(np.arange(4))
    full, half = learner(vas_lambda=2.0, init_weight=3.0), learner(vas_lambda=1.0,
                                                                   init_weight=1.5)
    a, b = full.update(batch, init, trust=0.5), half.update(batch, init)
    assert a["loss"] == pytest.approx(b["loss"], rel=1e-6)
    for x, y in zip(params(full.online), params(half.online), strict=True):
        torch.testing.assert_close(x, y)


def test_vas_trust_scales_lambda_alone():
    rng = np.random.default_rng(8)
    batch = random_batch(9, f=0.7)
    init = _init_buffer(rng).batch(np.arange(4))
    split, same = learner(vas_lambda=2.0, init_weight=3.0), learner(vas_lambda=2.0,
                                                                    init_weight=1.5)
    a, b = split.update(batch, init, trust=0.5, vas_trust=1.0), same.update(batch, init)
    assert a["loss"] == pytest.approx(b["loss"], rel=1e-6)
    for x, y in zip(params(split.online), params(same.online), strict=True):
        torch.testing.assert_close(x, y)


def test_init_weight_keeps_d_init_in_the_loss_and_zero_is_exactly_the_paper():
    rng = np.random.default_rng(6)
    batch = random_batch(7)
    init = _init_buffer(rng).batch(np.arange(4))
    kept, paper, plain = learner(init_weight=2.0), learner(init_weight=0.0), learner()
    s_kept = kept.update(batch, init)
    s_paper = paper.update(batch, init)
    plain.update(batch)
    for a, b in zip(params(paper.online), params(plain.online), strict=True):
        assert torch.equal(a, b)  # weight 0: D_init is ignored
    assert s_kept["init_loss"] > 0 and s_paper["init_loss"] == 0.0
    assert s_kept["loss"] == pytest.approx(s_paper["loss"] + 2.0 * s_kept["init_loss"], rel=1e-5)
    # with a large weight the updates bring the error on D_init down
    lrn = learner(init_weight=50.0, lr=1e-2)
    first = lrn.update(batch, init)["init_loss"]
    for _ in range(60):
        last = lrn.update(batch, init)["init_loss"]
    assert last < 0.3 * first


def test_the_policy_weights_are_a_polyak_average_of_the_online_ones():
    lrn = learner(policy_averaging=0.25)
    init = InitBuffer()
    rng = np.random.default_rng(3)
    for _ in range(4):
        actions = random_admissible(rng, 3)
        init.add(random_obs(rng), actions, rng.random(len(actions)))
    for _ in range(3):
        lrn.pretrain_step(init.sample(2, rng))
    assert all(torch.equal(a, b) for a, b in zip(params(lrn.averaged), params(lrn.online),
                                                  strict=True))  # training starts there
    for step in range(3):
        before = params(lrn.averaged)
        lrn.update(random_batch(step))
        expected = [a + 0.25 * (o - a) for a, o in zip(before, params(lrn.online), strict=True)]
        assert all(torch.allclose(a, e, atol=1e-7) for a, e in
                   zip(params(lrn.averaged), expected, strict=True))
    assert not all(torch.equal(a, o) for a, o in zip(params(lrn.averaged), params(lrn.online),
                                                      strict=True))
    obs, admissible = [random_obs(rng)], [random_admissible(rng, 4)]
    assert not np.allclose(lrn.policy_q_values(obs, admissible)[0],
                           lrn.q_values(obs, admissible)[0])  # the greedy policy's own weights

    restored = learner(policy_averaging=0.25)
    buffer = io.BytesIO()
    torch.save(lrn.state_dict(), buffer)
    buffer.seek(0)
    restored.load_state_dict(torch.load(buffer, weights_only=False))
    assert np.array_equal(restored.policy_q_values(obs, admissible)[0],
                          lrn.policy_q_values(obs, admissible)[0])
    assert learner().averaged is None  # 0: the greedy policy is the online network
    plain = learner()
    assert np.array_equal(plain.policy_q_values(obs, admissible)[0],
                          plain.q_values(obs, admissible)[0])


def test_the_learning_rate_rises_over_the_warmup_and_pretraining_uses_the_full_rate():
    lrn = learner(lr_warmup_updates=4, lr=1e-3)
    rates = []
    for step in range(6):
        lrn.update(random_batch(step))
        rates.append(lrn.optimizer.param_groups[0]["lr"])
    assert rates == pytest.approx([2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    rng = np.random.default_rng(0)
    init = InitBuffer()
    actions = random_admissible(rng, 3)
    init.add(random_obs(rng), actions, rng.random(3))
    fresh = learner(lr_warmup_updates=4, lr=1e-3)
    fresh.pretrain_step(init.sample(1, rng))
    assert fresh.optimizer.param_groups[0]["lr"] == 1e-3
