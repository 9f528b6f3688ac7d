"""One sequence at a time, resumed from the prefix it shares with the last: the same states as
nn.GRU over the whole sequence, and never states of other weights."""

from __future__ import annotations

import numpy as np
import torch
from agent_testlib import N_OBJECTS, N_TEMPLATES
from hypothesis import given, settings
from hypothesis import strategies as st
from test_agent_gru import GOAL, VOCAB, batches

from vias.agent.network import TDQNNetwork
from vias.agent.prefix_states import LastSequenceStates, _common_prefix
from vias.agent.tokenizer import pad_sequences


def _whole(gru: torch.nn.GRU, embedding: torch.nn.Embedding, row: np.ndarray) -> torch.Tensor:
    out, _ = gru(embedding(torch.from_numpy(row)).unsqueeze(0))
    return out[0, -1:]


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["duplicates", "prefixes", "none", "mix"]).flatmap(batches),
       st.integers(0, 2**16))
def test_each_state_equals_nn_gru_over_the_whole_sequence(rows, seed):
    """A walk through sequences that repeat, extend, cut and leave each other's prefixes."""
    torch.manual_seed(seed)
    gru, embedding = torch.nn.GRU(8, 16, batch_first=True), torch.nn.Embedding(VOCAB, 8)
    kept = LastSequenceStates()
    with torch.no_grad():
        for row in rows:
            torch.testing.assert_close(kept.final_state(gru, embedding, torch.from_numpy(row)),
                                       _whole(gru, embedding, row), rtol=1e-5, atol=1e-6)


def test_changed_weights_are_seen_however_they_change():
    """Adam's fused step leaves the tensors' version counters as they were; the states
    kept must still be dropped."""
    torch.manual_seed(0)
    gru, embedding = torch.nn.GRU(8, 16, batch_first=True), torch.nn.Embedding(VOCAB, 8)
    row = np.array([4, 5, 6, 7])
    kept = LastSequenceStates()
    with torch.no_grad():
        kept.final_state(gru, embedding, torch.from_numpy(row))
        stale = kept.final_state(gru, embedding, torch.from_numpy(row[:3]))  # kept, a prefix
    optimizer = torch.optim.Adam([*gru.parameters(), *embedding.parameters()], lr=0.1,
                                 fused=True)
    _whole(gru, embedding, row).sum().backward()
    optimizer.step()
    with torch.no_grad():
        after = kept.final_state(gru, embedding, torch.from_numpy(row[:3]))
        assert not torch.equal(after, stale)
        torch.testing.assert_close(after, _whole(gru, embedding, row[:3]))
        embedding.weight[5] += 1.0  # only a word of the shared prefix
        torch.testing.assert_close(kept.final_state(gru, embedding, torch.from_numpy(row)),
                                   _whole(gru, embedding, row))


def test_common_prefix():
    a = np.array([1, 2, 3, 4])
    assert _common_prefix(a, np.array([1, 2, 9])) == 2
    assert _common_prefix(a, a[:2]) == 2
    assert _common_prefix(a, a) == 4
    assert _common_prefix(a, np.array([7])) == 0
    assert _common_prefix(np.empty(0, dtype=np.int64), a) == 0


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(["prefixes", "mix"]).flatmap(batches), st.integers(0, 2**16))
def test_a_network_encodes_one_state_as_it_encodes_a_batch(rows, seed):
    """Both GRUs (the text and the goal sentence) of the network, one state at a time, against
    the same states encoded together."""
    torch.manual_seed(seed)
    net = TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS, 8, 16, goal_token=GOAL)
    tokens, lengths = pad_sequences(rows)
    with torch.no_grad():
        together = net.encode(tokens, lengths)
        for k, row in enumerate(rows):
            one, one_length = pad_sequences([row])
            torch.testing.assert_close(net.encode(one, one_length)[0], together[k],
                                       rtol=1e-5, atol=1e-6)


def test_forget_sequences_drops_the_kept_states():
    net = TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS, 8, 16, goal_token=GOAL)
    tokens, lengths = pad_sequences([np.array([4, GOAL, 6, 7])])
    with torch.no_grad():
        net.encode(tokens, lengths)
    assert all(kept._states is not None for kept in net._last_sequences.values())
    net.forget_sequences()
    assert all(kept._states is None for kept in net._last_sequences.values())
