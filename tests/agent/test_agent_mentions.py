"""MentionIndex against a naive reading of the text, and the network that uses it."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from vias.agent import AgentConfig, TDQNLearner, Tokenizer, collate
from vias.agent.mentions import MARKERS, PARTS, MentionIndex
from vias.agent.network import action_values
from vias.agent.replay.base import Transition
from vias.agent.tokenizer import pad_sequences

OBJECTS = ["", "plate", "plate 1", "plate 2", "kitchentable", "juice", "fridge"]
WORDS = ["goal", "put", "the", "on", "and", "you", "see", "a", "nothing", "walk", "to",
         "action", *MARKERS, *{w for name in OBJECTS for w in name.split()}]


def naive(text_words: list[str], name: str) -> list[bool]:
    """Split the words at the markers, then look for the name as a whole (not followed by a
    number) in each part."""
    parts, current = [[] for _ in PARTS], 0
    for word in text_words:
        if current < len(MARKERS) and word == MARKERS[current]:
            current += 1
        parts[current].append(word)
    target = name.split()
    found = []
    for words in parts:
        hit = False
        for i in range(len(words) - len(target) + 1):
            nxt = words[i + len(target)] if i + len(target) < len(words) else ""
            if words[i : i + len(target)] == target and not nxt.isdigit():
                hit = True
        found.append(hit and bool(name))
    return found


@st.composite
def texts(draw):
    body = [w for w in WORDS if w not in MARKERS]
    parts = [draw(st.lists(st.sampled_from([*body, "1", "2"]), max_size=8)) for _ in PARTS]
    words = parts[0]
    for marker, part in zip(MARKERS, parts[1:], strict=True):
        words = [*words, marker, *part]
    return words


@settings(max_examples=80, deadline=None)
@given(words=texts())
def test_features_match_a_naive_reading(words):
    tokenizer = Tokenizer([*WORDS, "1", "2"])
    index = MentionIndex.from_names(tokenizer, OBJECTS)
    tokens = torch.from_numpy(np.array(tokenizer.encode(" ".join(words)))).reshape(1, -1)
    objects = torch.arange(len(OBJECTS))
    got = index.features(tokens.expand(len(OBJECTS), -1), objects)
    expected = [naive(words, name) for name in OBJECTS]
    assert got.tolist() == [[float(v) for v in row] for row in expected]


@settings(max_examples=80, deadline=None)
@given(batch=st.lists(texts(), min_size=1, max_size=4), data=st.data())
def test_codes_of_a_batch_match_the_features_of_each_pair(batch, data):
    """The bits computed once per observation (packed codes, padded batch, cache) are the
    bits computed per (observation, object) pair from the tokens."""
    tokenizer = Tokenizer([*WORDS, "1", "2"])
    index = MentionIndex.from_names(tokenizer, OBJECTS)
    tokens, lengths = pad_sequences([tokenizer.encode(" ".join(w)) for w in batch])
    codes = index.codes(tokens, lengths)
    assert codes.shape == (len(batch), len(OBJECTS)) and codes.dtype == torch.uint8
    rows = torch.tensor(data.draw(st.lists(st.integers(0, len(batch) - 1), min_size=1)))
    objects = torch.tensor(data.draw(st.lists(st.integers(0, len(OBJECTS) - 1),
                                              min_size=len(rows), max_size=len(rows))))
    expected = index.features(tokens[rows], objects)
    assert torch.equal(MentionIndex.unpack(codes[rows, objects]), expected)
    assert torch.equal(index.codes(tokens, lengths), codes)  # from the cache, the same


@settings(max_examples=80, deadline=None)
@given(words=st.lists(st.sampled_from([*WORDS, "1", "2", "unknownword"]), min_size=1,
                      max_size=30))
def test_codes_match_the_features_on_any_word_order(words):
    """Markers repeated or out of order, names at the very end, words the vocabulary lacks:
    the per-observation scan still agrees with the per-pair reference."""
    tokenizer = Tokenizer([*WORDS, "1", "2"])
    index = MentionIndex.from_names(tokenizer, OBJECTS)
    tokens, lengths = pad_sequences([tokenizer.encode(" ".join(words))])
    objects = torch.arange(len(OBJECTS))
    expected = index.features(tokens.expand(len(OBJECTS), -1), objects)
    assert torch.equal(MentionIndex.unpack(index.codes(tokens, lengths)[0]), expected)


def test_a_vocabulary_without_the_markers_is_refused():
    with pytest.raises(ValueError, match="marker"):
        MentionIndex.from_names(Tokenizer(["plate", "table"]), ["", "plate"])


def _learner(seed=0, **kw):
    tokenizer = Tokenizer([*WORDS, "1", "2"])
    config = AgentConfig(embedding_dim=8, hidden_size=16, mentions=True, **kw)
    index = MentionIndex.from_names(tokenizer, OBJECTS)
    return tokenizer, TDQNLearner(config, tokenizer.vocab_size, 3, len(OBJECTS), [1, 2, 0],
                                  seed, goal_token=tokenizer.ids["obs"], mentions=index)


def test_the_argument_heads_read_the_bits_of_the_observation_they_score():
    tokenizer, learner = _learner()
    with torch.no_grad():  # the argument layer of the bits, so that a bit moves the value
        learner.online.arg0_mention.weight.fill_(0.5)
    juice = torch.tensor([[0, 5, 0]])  # walk to the juice
    plain = tokenizer.encode("goal put the plate on the kitchentable obs you see a fridge")
    named = tokenizer.encode("goal put the juice on the kitchentable obs you see a fridge")
    with torch.no_grad():
        heads = learner.online(*pad_sequences([plain, named]))
        q_plain, q_named = (
            action_values(heads, torch.tensor([row]), juice, learner.arity) for row in (0, 1)
        )
        heads.arg0[1] = heads.arg0[0]  # the same state features: only the bits differ now
        q_bits = action_values(heads, torch.tensor([1]), juice, learner.arity)
    assert heads.mentions is not None and q_bits.item() != q_plain.item()
    assert q_named.item() != q_plain.item()


def test_target_cache_gives_the_same_targets_with_mentions():
    tokenizer = Tokenizer([*WORDS, "1", "2"])
    rng = np.random.default_rng(0)
    texts = ["goal put the juice on the kitchentable obs you see a fridge hold nothing",
             "goal put the plate 1 on the kitchentable obs you see a plate 1 hold juice",
             "goal walk to the fridge obs you see a fridge and a plate 2 previous walk"]
    adm = np.array([[0, 5, 0], [0, 6, 0], [1, 2, 4], [2, 0, 0]])
    ts = [Transition(tokenizer.encode(texts[i % 3]), tuple(adm[i % 4]), float(rng.random() < .3),
                     tokenizer.encode(texts[(i + 1) % 3]), False, adm) for i in range(9)]
    batch = collate(ts, np.arange(9))
    _, plain = _learner(target_cache_size=0)
    _, cached = _learner(target_cache_size=100)
    for _ in range(3):
        a, b = plain.update(batch), cached.update(batch)
        np.testing.assert_allclose(a["td_errors"], b["td_errors"], rtol=1e-5, atol=1e-6)
