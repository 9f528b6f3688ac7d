"""Where an action's objects are named in the observation text.

For an observation and an object of the vocabulary, four bits: the object's name occurs in
the goal, in the description of the room, among what the agent holds, in the previous
action. The observation is the paper's text, "Goal: ... Obs: ... You hold ... Previous
action: ...", so the parts are found by the marker words that open them.

Why: an argument head that must tell "grab the juice" (named in the goal) from "grab the
cheese" (not named) has to match the word in the goal to the object it scores. A GRU state
and a per-object weight vector can learn that match for every object one by one, from the
goals it has seen; on goals and homes it has not seen it often fails (with the exact
critic, VIS reached 0.67 success on Prepare Food's held-out instances, 0.87 with these
bits). The bits are read off the tokens the agent sees, nothing more.

The bits depend on the observation and the object only, so they are computed once per
distinct observation, for every object at once (``codes``, a cache keyed by the tokens),
packed into one byte per object; a batch gathers the bytes of its pairs (``unpack``).
``features`` computes the same bits per pair from the tokens (the reference the tests use).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from vias.agent.tokenizer import PAD_ID

PARTS = ("goal", "description", "held", "previous action")
MARKERS = ("obs", "hold", "previous")  # the words that open the parts after the goal
CACHE_SIZE = 200_000  # distinct observations whose codes are kept (one byte per object each)


class MentionIndex:
    """The token ids of every object name, and the features of (observation, object) pairs."""

    n_features = len(PARTS)

    def __init__(self, name_tokens: torch.Tensor, number_tokens: Sequence[int],
                 marker_tokens: Sequence[int]):
        """name_tokens: [n_objects, K] token ids of each object's name, padded with 0 (row 0,
        the empty slot, all 0); number_tokens: the ids of number words ("plate" must not
        match "plate 1"); marker_tokens: the ids of MARKERS, in order."""
        if name_tokens.ndim != 2:
            raise ValueError("name_tokens must be [n_objects, K]")
        if len(marker_tokens) != len(MARKERS):
            raise ValueError(f"need the ids of the markers {MARKERS}")
        self.name_tokens = name_tokens.to(torch.long)
        self.name_lengths = (self.name_tokens != PAD_ID).sum(1)
        self.number_tokens = torch.tensor(sorted(set(number_tokens)), dtype=torch.long)
        self.marker_tokens = [int(m) for m in marker_tokens]
        self._names = self.name_tokens.numpy()
        self._name_lengths = self.name_lengths.numpy()
        self._numbers = self.number_tokens.numpy()
        self._bit_weights = np.array([1 << k for k in range(self.n_features)], dtype=np.uint8)
        self._codes: dict[bytes, np.ndarray] = {}
        # each name (its tokens) -> the objects it names; the lengths of names, longest first
        self._objects_named: dict[tuple[int, ...], list[int]] = {}
        for obj, (row, length) in enumerate(zip(self._names.tolist(),
                                                self._name_lengths.tolist(), strict=True)):
            if length > 0:
                self._objects_named.setdefault(tuple(row[:length]), []).append(obj)
        self._lengths_named = sorted({len(name) for name in self._objects_named}, reverse=True)
        self._longest_name = self._lengths_named[0] if self._lengths_named else 0
        self._number_set = frozenset(self._numbers.tolist())

    def __deepcopy__(self, memo) -> MentionIndex:
        return self  # immutable but for its cache of a pure function: the target net shares it

    @classmethod
    def from_names(cls, tokenizer, names: Sequence[str]) -> MentionIndex:
        """The index of the object names ``names`` (index 0 = the empty slot) for a tokenizer."""
        encoded = [list(tokenizer.encode(name)) if name else [] for name in names]
        width = max(1, max(len(e) for e in encoded))
        rows = torch.zeros(len(names), width, dtype=torch.long)
        for i, ids in enumerate(encoded):
            rows[i, : len(ids)] = torch.tensor(ids, dtype=torch.long)
        numbers = [i for w, i in tokenizer.ids.items() if w.isdigit()]
        missing = [m for m in MARKERS if m not in tokenizer.ids]
        if missing:
            raise ValueError(f"the vocabulary lacks the marker word(s) {missing}")
        return cls(rows, numbers, [tokenizer.ids[m] for m in MARKERS])

    def observation_codes(self, tokens: np.ndarray) -> np.ndarray:
        """One byte per object [n_objects] uint8: bit k says whether the object is named in
        part k of the observation ``tokens`` [T] (no padding). Cached per observation."""
        key = tokens.tobytes()
        codes = self._codes.get(key)
        if codes is None:
            codes = self._compute_codes(tokens)
            if len(self._codes) >= CACHE_SIZE:
                self._codes.clear()
            self._codes[key] = codes
        return codes

    def codes(self, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """[U, n_objects] uint8 codes of a batch of padded observations [U, T]."""
        rows = tokens.cpu().numpy()
        return torch.from_numpy(np.stack([
            self.observation_codes(rows[i, :n]) for i, n in enumerate(lengths.tolist())
        ])).to(tokens.device)

    @classmethod
    def unpack(cls, codes: torch.Tensor) -> torch.Tensor:
        """[M] uint8 codes -> [M, 4] float bits (the features of ``features``)."""
        shifts = torch.arange(cls.n_features, dtype=torch.uint8, device=codes.device)
        return ((codes.unsqueeze(1) >> shifts) & 1).to(torch.float32)

    def _compute_codes(self, tokens: np.ndarray) -> np.ndarray:
        """The codes of one observation: a scan of its positions, each looked up against the
        names of every length (``features`` computes the same bits per pair, in torch)."""
        ids = tokens.tolist()
        # no name holds the padding, so none matches past the end
        padded = ids + [PAD_ID] * (self._longest_name + 1)
        markers = self.marker_tokens
        codes = np.zeros(len(self._names), dtype=np.uint8)
        seen: set[int] = set()
        for position, token in enumerate(ids):
            if token in markers:
                seen.add(token)
            bit = 1 << len(seen)  # the part: how many markers have opened by here
            for length in self._lengths_named:
                objects = self._objects_named.get(tuple(padded[position : position + length]))
                if objects and padded[position + length] not in self._number_set:
                    codes[objects] |= bit  # "plate" is not "plate 1"
        return codes

    def features(self, tokens: torch.Tensor, objects: torch.Tensor) -> torch.Tensor:
        """[M, 4] floats: whether object ``objects[i]`` is named in each part of ``tokens[i]``.

        tokens: [M, T] padded token ids (one row per pair); objects: [M] vocabulary ids.
        """
        names = self.name_tokens[objects]  # [M, K]
        lengths = self.name_lengths[objects]  # [M]
        width = names.shape[1]
        padded = torch.cat([tokens, tokens.new_zeros(len(tokens), width + 1)], 1)
        shifted = [padded[:, j : j + tokens.shape[1]] for j in range(width + 1)]
        match = lengths.unsqueeze(1) > 0  # the empty slot is never named
        for j in range(width):
            used = (j < lengths).unsqueeze(1)
            match = match & (~used | (shifted[j] == names[:, j : j + 1]))
        after = torch.stack(shifted, 0).gather(
            0, lengths.view(1, -1, 1).expand(1, *tokens.shape)
        )[0]  # the token after the name
        match = match & ~torch.isin(after, self.number_tokens)  # "plate" is not "plate 1"
        part = sum(torch.cumsum((tokens == m).long(), 1).clamp(max=1) for m in self.marker_tokens)
        return torch.stack([(match & (part == k)).any(1) for k in range(self.n_features)],
                           1).to(torch.float32)
