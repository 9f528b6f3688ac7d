"""benchmarks/studies/lockstep_gru.py: several runs' GRU forwards in one loop give each run's
own."""

from __future__ import annotations

import numpy as np
import torch
from experiments_testlib import load_benchmark

from vias.agent.gru import _forward_steps


def test_runs_in_lockstep_give_each_runs_own_states():
    module = load_benchmark("studies/lockstep_gru")
    rng = np.random.default_rng(0)
    stem = rng.integers(1, 9, size=12)
    tries = []
    for run in range(3):  # runs of other sizes and depths, sharing prefixes within a run
        sequences = [np.concatenate([stem[: rng.integers(1, 12)],
                                     rng.integers(1, 9, size=rng.integers(1, 6 + run))])
                     for _ in range(4 + 3 * run)]
        tries.append(module.trie_of(sequences))
    hidden = 5
    generator = torch.Generator().manual_seed(1)
    gis = [torch.randn(t.n_nodes, 3 * hidden, generator=generator) for t in tries]
    w_hh = torch.randn(3, 3 * hidden, hidden, generator=generator)
    b_hn = torch.randn(3, hidden, generator=generator)
    together = module.lockstep_forward(gis, w_hh, b_hn, tries)
    width = module.padded_layout(gis, tries)[2]
    assert sum(width) >= max(t.n_nodes for t in tries)  # each depth fits the widest run
    for run, trie in enumerate(tries):
        own = _forward_steps(gis[run], w_hh[run], b_hn[run], trie)[0]
        torch.testing.assert_close(together[run], own, rtol=1e-5, atol=1e-6)
