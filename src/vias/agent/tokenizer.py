"""Word-level tokenizer over the environment's own vocabulary (no download).

Text is lowercased and split on anything that is not a letter or a digit, so
"kitchentable, (257)" gives ["kitchentable", "257"]. Id 0 is padding, id 1 an unknown word.
Words given as ``skip`` get no id and are left out (``FILLER_WORDS``: the articles and the
fixed phrasing of the paper's observation text, which tell the agent nothing; without them
an observation is about 40% shorter, and so is the recurrence that reads it).
Observations repeat a lot, so ``encode`` keeps a cache of the texts it has seen; cached arrays
are read-only and shared, which also lets a replay buffer store a repeated observation once.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import torch

PAD_ID = 0
UNK_ID = 1
PAD_TOKEN = "<pad>"
UNK_TOKEN = "<unk>"

_WORD = re.compile(r"[^\W_]+")  # runs of letters and digits
# "Goal: put the plate on the kitchentable. Obs: You are in the kitchen. You see a ..."
FILLER_WORDS = ("a", "an", "the", "some", "you", "are", "see", "it", "goal", "action")


def split_words(text: str) -> list[str]:
    """Lowercase words and numbers of a text, in order."""
    return _WORD.findall(text.lower())


class Tokenizer:
    """Maps text to int64 token ids with a fixed vocabulary.

    ``vocabulary``: words or whole texts; every word found in them gets an id (sorted, so the
    ids do not depend on the order the environment lists its words in).
    """

    def __init__(self, vocabulary: Iterable[str], max_len: int = 128, cache_size: int = 100_000,
                 skip: Iterable[str] = ()):
        if max_len < 1:
            raise ValueError(f"Tokenizer max_len must be >= 1, got {max_len}")
        self.skip = frozenset(w.lower() for w in skip)
        words = sorted({w for text in vocabulary for w in split_words(text)} - self.skip)
        self.words: list[str] = [PAD_TOKEN, UNK_TOKEN, *words]
        self.ids: dict[str, int] = {w: i for i, w in enumerate(self.words)}
        self.max_len = int(max_len)
        self.cache_size = int(cache_size)
        self._cache: dict[str, np.ndarray] = {}

    @property
    def vocab_size(self) -> int:
        return len(self.words)

    def encode(self, text: str) -> np.ndarray:
        """Token ids of ``text`` (at most ``max_len``, truncated at the end), read-only int64."""
        ids = self._cache.get(text)
        if ids is None:
            get, skip = self.ids.get, self.skip
            words = [w for w in split_words(text) if w not in skip]
            ids = np.array([get(w, UNK_ID) for w in words[: self.max_len]], dtype=np.int64)
            ids.setflags(write=False)
            if len(self._cache) >= self.cache_size:
                self._cache.clear()
            self._cache[text] = ids
        return ids

    def encode_batch(self, texts: Sequence[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """Padded ids [B, T] (T = longest, at least 1) and lengths [B], both LongTensor."""
        return pad_sequences([self.encode(t) for t in texts])

    def decode(self, ids: Iterable[int]) -> str:
        """Words of the ids, padding dropped (for debugging and logs)."""
        return " ".join(self.words[i] for i in ids if i != PAD_ID)

    def to_dict(self) -> dict[str, Any]:
        return {"words": list(self.words[2:]), "max_len": self.max_len,
                "skip": sorted(self.skip)}

    @classmethod
    def from_dict(cls, state: dict[str, Any]) -> Tokenizer:
        tokenizer = cls(state["words"], max_len=state["max_len"], skip=state.get("skip", ()))
        if tokenizer.words[2:] != list(state["words"]):
            raise ValueError("Tokenizer.from_dict: the stored words are not a valid vocabulary")
        return tokenizer


def pad_sequences(seqs: Sequence[np.ndarray]) -> tuple[torch.Tensor, torch.Tensor]:
    """Right-pad int sequences with PAD_ID: (LongTensor [B, T], lengths LongTensor [B]).

    T is the longest length, at least 1, so an empty sequence becomes one padding token.
    """
    lengths = np.fromiter((len(s) for s in seqs), dtype=np.int64, count=len(seqs))
    width = max(int(lengths.max()) if len(seqs) else 0, 1)
    out = np.zeros((len(seqs), width), dtype=np.int64)
    if len(seqs):
        out[np.arange(width) < lengths[:, None]] = np.concatenate(seqs)
    return torch.from_numpy(out), torch.from_numpy(lengths)
