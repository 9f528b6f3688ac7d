"""benchmarks/studies/lockstep_ceiling.py: R runs' copies of a batch share nothing but their
kept ids."""

from __future__ import annotations

import numpy as np
import pytest
from experiments_testlib import load_benchmark

from vias.agent import Tokenizer
from vias.train.config import RunConfig


@pytest.fixture
def task():
    """The benchmark, and Prepare Food's config and tokenizer."""
    config = RunConfig(task="prepare-food", method="tdqn", critic="none")
    tokenizer = Tokenizer(config.make_env("train").vocabulary_words(),
                          max_len=config.agent.max_tokens)
    return load_benchmark("studies/lockstep_ceiling"), config, tokenizer


def test_runs_copies_share_no_prefix_and_keep_the_part_markers(task):
    module, config, tokenizer = task
    trie_of = load_benchmark("studies/lockstep_gru").trie_of
    walk = module.random_walk(config, tokenizer, 60)
    vocab, kept = tokenizer.vocab_size, module.kept_ids(tokenizer)
    batch = [step["obs"] for step in walk.steps[::3]]
    copies = [[module.run_tokens(t, run, vocab, kept) for t in batch] for run in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(copies[0], batch, strict=True))
    for run, copy in enumerate(copies):
        assert all(int(t.max()) < (run + 1) * vocab for t in copy)
        for moved, own in zip(copy, batch, strict=True):  # the goal GRU reads as much
            assert np.array_equal(np.isin(moved, kept), np.isin(own, kept))
            assert np.array_equal(moved[np.isin(own, kept)], own[np.isin(own, kept)])
    # within a run the batch shares prefixes; across runs nothing: each node is one run's
    own_nodes = trie_of(batch).n_nodes
    assert own_nodes < sum(len(t) for t in batch)
    assert trie_of([t for copy in copies for t in copy]).n_nodes == 3 * own_nodes


def test_each_tail_is_what_its_state_adds_to_the_prefix_it_shares_with_the_one_before(task):
    module, config, tokenizer = task
    walk = module.random_walk(config, tokenizer, 40)
    pooled = module.Pooled(config, tokenizer, walk, 2)
    for states, tails in zip(pooled.states, pooled.tails, strict=True):
        assert len(tails) == len(states) and np.array_equal(tails[0], states[0][0])
        for (before, _), (now, _), tail in zip(states, states[1:], tails[1:], strict=False):
            shared = len(now) - len(tail)
            assert len(tail) >= 1 and np.array_equal(now[shared:], tail)
            assert np.array_equal(now[:shared], before[:shared])  # resumed from a shared prefix
            # and no longer a prefix could be shared (but the tail keeps its last token)
            assert shared == len(now) - 1 or shared == len(before) or now[shared] != before[shared]
    assert sum(len(t) for t in pooled.tails[0]) < sum(len(t) for t, _ in pooled.states[0])
