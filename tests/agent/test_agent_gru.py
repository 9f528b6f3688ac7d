"""The GRU over the prefix trie: its trie, and its outputs and gradients against nn.GRU on
batches with duplicates, shared prefixes and none."""

from __future__ import annotations

from unittest import mock

import numpy as np
import torch
from agent_testlib import N_OBJECTS, N_TEMPLATES
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent.gru import PrefixTrie
from vias.agent.network import TDQNNetwork
from vias.agent.tokenizer import pad_sequences

VOCAB = 12  # few words: rows collide often
GOAL = 3  # the goal encoder's marker word


@st.composite
def batches(draw, kind: str | None = None, first_word: int = 1):
    """Sequences drawn as a base, cut, and given a fresh tail: ``kind`` "duplicates" (whole
    copies), "prefixes" (cuts and tails), "none" (every row its own), or a mix. Words from
    ``first_word`` on (the tokenizer's are >= 1: 0 is its padding)."""
    words = st.integers(first_word, VOCAB - 1)
    kind = kind or draw(st.sampled_from(["duplicates", "prefixes", "none", "mix"]))
    bases = draw(st.lists(st.lists(words, min_size=1, max_size=10), min_size=1, max_size=4))
    rows = []
    for _ in range(draw(st.integers(1, 9))):
        if kind == "none":
            rows.append(draw(st.lists(words, min_size=1, max_size=10)))
            continue
        base = draw(st.sampled_from(bases))
        if kind == "duplicates":
            rows.append(base)
            continue
        cut = draw(st.integers(1, len(base)))
        rows.append(base[:cut] + draw(st.lists(words, max_size=4)))
    return [np.array(r, dtype=np.int64) for r in rows]


def distinct_prefixes(rows: list[np.ndarray]) -> set[tuple[int, ...]]:
    return {tuple(r[: t + 1]) for r in rows for t in range(len(r))}


@settings(max_examples=60, deadline=None)
@given(batches(first_word=0))  # the padding id inside a sequence too
def test_the_trie_has_one_node_per_distinct_prefix(rows):
    tokens, lengths = pad_sequences(rows)
    trie = PrefixTrie.from_tokens(tokens, lengths)
    flat = tokens.reshape(-1)
    prefixes: list[tuple[int, ...]] = []  # of each node, depth-major
    start = 0
    for depth, size in enumerate(trie.sizes):
        for j in range(size):
            parent = () if depth == 0 else prefixes[start - trie.sizes[depth - 1] + int(
                trie.parent[start + j])]
            prefixes.append((*parent, int(flat[trie.token_index[start + j]])))
        start += size
    assert len(prefixes) == len(set(prefixes)) == len(distinct_prefixes(rows))
    assert set(prefixes) == distinct_prefixes(rows)
    for row, last in zip(rows, trie.last_index.tolist(), strict=True):
        assert prefixes[last] == tuple(row)  # each sequence ends at its own full prefix


def _encodings_and_gradients(net: TDQNNetwork, tokens, lengths, weight):
    h = net.encode(tokens, lengths)
    (h * weight).sum().backward()
    grads = {k: p.grad.clone() for k, p in net.named_parameters() if p.grad is not None}
    return h.detach(), grads


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["duplicates", "prefixes", "none", "mix"]).flatmap(batches),
       st.integers(0, 2**16), st.booleans())
def test_outputs_and_gradients_equal_nn_gru(rows, seed, goal_encoder):
    """Both GRUs (the whole text and the goal sentence), each input-projection path."""
    tokens, lengths = pad_sequences(rows)
    torch.manual_seed(seed)
    vocab = VOCAB if seed % 2 else 500  # a table of W_ih e per word, or a projection per node
    goal = GOAL if goal_encoder else None
    trie = TDQNNetwork(vocab, N_TEMPLATES, N_OBJECTS, 8, 16, recurrence="packed", goal_token=goal)
    native = TDQNNetwork(vocab, N_TEMPLATES, N_OBJECTS, 8, 16, recurrence="native",
                         goal_token=goal)
    native.load_state_dict(trie.state_dict())
    weight = torch.randn(len(rows), 32 if goal_encoder else 16)
    h_trie, g_trie = _encodings_and_gradients(trie, tokens, lengths, weight)
    h_native, g_native = _encodings_and_gradients(native, tokens, lengths, weight)
    torch.testing.assert_close(h_trie, h_native, rtol=1e-5, atol=1e-6)
    assert g_trie.keys() == g_native.keys()
    for key in g_trie:
        torch.testing.assert_close(g_trie[key], g_native[key], rtol=1e-4, atol=1e-5, msg=key)
    # without gradients (targets, acting on many states, evaluation), at any batch size
    with torch.no_grad(), mock.patch("vias.agent.network.NATIVE_BELOW", 0):
        torch.testing.assert_close(trie.encode(tokens, lengths), h_native, rtol=1e-5, atol=1e-6)


def test_identical_rows_cost_one_path_and_get_identical_states():
    row = np.array([4, 5, 6, 7])
    tokens, lengths = pad_sequences([row, row[:2], row, np.array([4, 5, 9])])
    trie = PrefixTrie.from_tokens(tokens, lengths)
    assert trie.n_nodes == 5  # 4, 45, 456, 4567, 459
    assert trie.last_index[0] == trie.last_index[2]
    net = TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS, 8, 16)
    with torch.no_grad():
        h = net.encode(tokens, lengths)
    assert torch.equal(h[0], h[2])
