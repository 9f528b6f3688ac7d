"""Network shapes, the packed GRU against nn.GRU, and action_values against a naive loop."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from agent_testlib import ARITY, N_OBJECTS, N_TEMPLATES, VOCAB, random_admissible, random_obs
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent.network import (
    NATIVE_BELOW,
    Heads,
    TDQNNetwork,
    action_values,
    arity_tensor,
    head_values,
)
from vias.agent.tokenizer import pad_sequences


def make_net(seed=0, **kw) -> TDQNNetwork:
    torch.manual_seed(seed)
    return TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS, embedding_dim=8, hidden_size=16, **kw)


def batch_of(rng, n, lo=1, hi=12):
    return pad_sequences([random_obs(rng, lo, hi) for _ in range(n)])


def test_head_shapes():
    tokens, lengths = batch_of(np.random.default_rng(0), 5)
    heads = make_net(heads="independent")(tokens, lengths)
    assert heads.template.shape == (5, N_TEMPLATES)
    assert heads.arg0.shape == heads.arg1.shape == (5, N_OBJECTS)
    assert heads.scorer is None
    conditioned = make_net()(tokens, lengths)  # argument features, scored per action
    assert conditioned.arg0.shape == conditioned.arg1.shape == (5, 16)
    assert conditioned.scorer is not None


def test_conditioned_heads_equal_a_naive_per_action_formula():
    net = make_net()
    tokens, lengths = batch_of(np.random.default_rng(5), 3)
    heads = net(tokens, lengths)
    rng = np.random.default_rng(6)
    adms = [random_admissible(rng) for _ in range(3)]
    rows = torch.from_numpy(np.repeat(np.arange(3), [len(a) for a in adms]))
    acts = torch.from_numpy(np.concatenate(adms))
    got = action_values(heads, rows, acts, ARITY)
    for q, row, (u, x, y) in zip(got.tolist(), rows.tolist(), acts.tolist(), strict=True):
        values = [heads.template[row, u].item()]
        for slot, obj, feats in ((0, x, heads.arg0), (1, y, heads.arg1)):
            if ARITY[u] > slot:
                context = (net.arg0_template, net.arg1_template)[slot].weight[u]
                out = (net.arg0_head, net.arg1_head)[slot]
                hidden = torch.relu(feats[row] + context)
                values.append((hidden @ out.weight[obj] + out.bias[obj]).item())
        assert q == pytest.approx(sum(values) / len(values), rel=1e-5, abs=1e-6)


def test_the_same_object_gets_template_specific_values():
    net = make_net()
    heads = net(*batch_of(np.random.default_rng(1), 1))
    rows = torch.zeros(2, dtype=torch.long)
    one_arg = [u for u in range(N_TEMPLATES) if ARITY[u] == 1][:2]
    acts = torch.tensor([[one_arg[0], 3, 0], [one_arg[1], 3, 0]])
    q_x = heads.scorer.values(0, heads, rows, acts[:, 0], acts[:, 1])
    assert q_x[0].item() != q_x[1].item()


def test_goal_encoder_reads_only_the_goal_sentence():
    marker = 7
    net = make_net(goal_token=marker)
    goal, rest = [4, 9, 13], [5, 6, 11, 12]
    base = torch.tensor([[*goal, marker, *rest]])
    other_rest = torch.tensor([[*goal, marker, 12, 11, 6, 5]])
    other_goal = torch.tensor([[4, 13, 9, marker, *rest]])
    lengths = torch.tensor([8])
    with torch.no_grad():
        h = net.encode(base, lengths)
        assert h.shape == (1, 32)
        assert torch.equal(h[:, 16:], net.encode(other_rest, lengths)[:, 16:])
        assert not torch.equal(h[:, 16:], net.encode(other_goal, lengths)[:, 16:])


def test_padding_does_not_change_the_encoding():
    net = make_net()
    obs = np.array([4, 9, 13, 2])
    alone = net.encode(*pad_sequences([obs]))
    padded = net.encode(*pad_sequences([obs, np.arange(2, 14)]))[:1]
    torch.testing.assert_close(alone, padded, rtol=1e-5, atol=1e-6)


@settings(max_examples=15, deadline=None)
@given(st.integers(1, 9), st.integers(0, 2**31), st.booleans())
def test_packed_gru_matches_nn_gru_values_and_gradients(n, seed, big_vocab):
    """The hand-written backward gives nn.GRU's gradients, for both input-projection paths."""
    rng = np.random.default_rng(seed)
    tokens, lengths = batch_of(rng, n)
    vocab = 500 if big_vocab else VOCAB  # > tokens in batch: per-token projection, not a table
    torch.manual_seed(seed % 1000)
    packed = TDQNNetwork(vocab, N_TEMPLATES, N_OBJECTS, 8, 16, recurrence="packed")
    native = TDQNNetwork(vocab, N_TEMPLATES, N_OBJECTS, 8, 16, recurrence="native")
    native.load_state_dict(packed.state_dict())
    weight = torch.randn(n, 16, generator=torch.Generator().manual_seed(seed % 1000))
    grads = []
    for net in (packed, native):
        h = net.encode(tokens, lengths)
        (h * weight).sum().backward()
        grads.append({k: p.grad.clone() for k, p in net.named_parameters() if p.grad is not None})
        grads[-1]["h"] = h.detach()
    assert grads[0].keys() == grads[1].keys()
    for key in grads[0]:
        torch.testing.assert_close(grads[0][key], grads[1][key], rtol=1e-4, atol=1e-5, msg=key)


@pytest.mark.parametrize("n", [3, NATIVE_BELOW + 5])  # no-grad: nn.GRU below, packed above
def test_no_grad_path_equals_grad_path(n):
    net = make_net()
    tokens, lengths = batch_of(np.random.default_rng(3), n)
    with torch.no_grad():
        a = net(tokens, lengths)
    b = net(tokens, lengths)
    for x, y in zip(a[:3], b[:3], strict=True):
        torch.testing.assert_close(x, y.detach(), rtol=1e-5, atol=1e-6)


def naive_action_value(heads: Heads, row: int, action, arity) -> float:
    u, x, y = (int(v) for v in action)
    vals = [heads.template[row, u].item()]
    if arity[u] >= 1:
        vals.append(heads.arg0[row, x].item())
    if arity[u] >= 2:
        vals.append(heads.arg1[row, y].item())
    return sum(vals) / len(vals)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31))
def test_action_values_equal_naive_loop(seed):
    rng = np.random.default_rng(seed)
    b = int(rng.integers(1, 5))
    g = torch.Generator().manual_seed(seed % 1000)
    heads = Heads(
        torch.randn(b, N_TEMPLATES, generator=g),
        torch.randn(b, N_OBJECTS, generator=g),
        torch.randn(b, N_OBJECTS, generator=g),
    )
    adms = [random_admissible(rng) for _ in range(b)]
    rows = torch.from_numpy(np.repeat(np.arange(b), [len(a) for a in adms]))
    acts = torch.from_numpy(np.concatenate(adms))
    got = action_values(heads, rows, acts, ARITY)
    want = [naive_action_value(heads, int(r), a, ARITY) for r, a in zip(rows, acts, strict=True)]
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-6, atol=1e-7)


def test_arity_0_1_2_use_exactly_their_heads():
    # unused heads hold inf: a correct mean never touches them
    inf = float("inf")
    heads = Heads(
        torch.tensor([[1.0, 2.0, 3.0]]),
        torch.tensor([[inf, 10.0, inf]]),
        torch.tensor([[inf, inf, 30.0]]),
    )
    arity = [0, 1, 2]
    acts = torch.tensor([[0, 0, 0], [1, 1, 0], [2, 1, 2]])
    q = action_values(heads, torch.zeros(3, dtype=torch.long), acts, arity)
    np.testing.assert_allclose(
        q.numpy(), [1.0, (2.0 + 10.0) / 2, (3.0 + 10.0 + 30.0) / 3], rtol=1e-6
    )
    values, mask = head_values(heads, torch.zeros(3, dtype=torch.long), acts, arity_tensor(arity))
    assert mask.tolist() == [[True, False, False], [True, True, False], [True, True, True]]
    assert values[0, 1:].tolist() == [0.0, 0.0]


def test_arity_validation():
    with pytest.raises(ValueError):
        arity_tensor([0, 3])
    with pytest.raises(ValueError):
        TDQNNetwork(10, 2, 3, recurrence="lstm")
