from __future__ import annotations

import numpy as np
import pytest
import torch

from vias.agent.tokenizer import FILLER_WORDS, PAD_ID, UNK_ID, Tokenizer, pad_sequences, split_words

OBS = (
    "Goal: put the plate on the kitchentable. Obs: You are in the kitchen. You see a "
    "kitchentable, a kitchencounter with a plate on it, a fridge (closed). You hold nothing. "
    "Previous action: walk to the kitchen."
)


def test_split_lowercases_and_keeps_numbers():
    assert split_words("Walk to <Plate> (257), then_put it!") == [
        "walk",
        "to",
        "plate",
        "257",
        "then",
        "put",
        "it",
    ]


def test_ids_sorted_independent_of_order_and_unknown_maps_to_1():
    a = Tokenizer(["plate kitchentable", "fridge"])
    b = Tokenizer(["fridge", "kitchentable", "plate"])
    assert a.words == b.words == ["<pad>", "<unk>", "fridge", "kitchentable", "plate"]
    ids = a.encode("Plate, TV fridge")
    assert ids.tolist() == [a.ids["plate"], UNK_ID, a.ids["fridge"]]
    assert ids.dtype == np.int64 and PAD_ID not in ids


def test_encode_truncates_and_is_cached_read_only():
    tok = Tokenizer([OBS], max_len=10)
    ids = tok.encode(OBS)
    assert len(ids) == 10 and tok.decode(ids).startswith("goal put the plate")
    assert tok.encode(OBS) is ids  # cache hit: the very same array
    with pytest.raises(ValueError):
        ids[0] = 5


def test_encode_batch_pads_with_zeros():
    tok = Tokenizer([OBS])
    tokens, lengths = tok.encode_batch(["walk to the kitchen", "plate", ""])
    assert tokens.dtype == torch.long and tokens.shape == (3, 4)
    assert lengths.tolist() == [4, 1, 0]
    assert tokens[1, 1:].tolist() == [0, 0, 0] and tokens[2].tolist() == [0, 0, 0, 0]
    assert tokens[0].tolist() == tok.encode("walk to the kitchen").tolist()


def test_pad_sequences_empty_batch_and_width_at_least_one():
    tokens, lengths = pad_sequences([np.zeros(0, dtype=np.int64)])
    assert tokens.shape == (1, 1) and lengths.tolist() == [0]


def test_dict_round_trip():
    tok = Tokenizer([OBS], max_len=33)
    back = Tokenizer.from_dict(tok.to_dict())
    assert back.words == tok.words and back.max_len == 33
    assert back.encode(OBS).tolist() == tok.encode(OBS).tolist()


def test_cache_is_bounded():
    tok = Tokenizer(["a b c"], cache_size=3)
    for i in range(10):
        tok.encode(f"a {i}")
    assert len(tok._cache) <= 3


def test_skipped_words_get_no_id_and_are_left_out_and_the_state_round_trips():
    full = Tokenizer([OBS])
    short = Tokenizer([OBS], skip=FILLER_WORDS)
    assert all(w not in short.ids for w in FILLER_WORDS)
    kept = [w for w in full.decode(full.encode(OBS)).split() if w not in FILLER_WORDS]
    assert short.decode(short.encode(OBS)).split() == kept
    assert len(short.encode(OBS)) < len(full.encode(OBS))
    again = Tokenizer.from_dict(short.to_dict())
    assert np.array_equal(again.encode(OBS), short.encode(OBS))
