"""What stepping several runs in lockstep would buy the GRU: one loop of calls for all of them.

    python benchmarks/studies/lockstep_gru.py [--task prepare-food] [--batch 32] [--runs 1,2,5,10]
                                      [--repeats 30]

At today's batch most of a TD update is the fixed cost of its torch calls
(``update_speed.py --floor``), the same for one row as for many. The grid trains ten seeds of
each cell with the same settings, so the seeds could take their steps together, each call
carrying every seed's tensors. This measures that lead on the GRU's forward, the loop of
``vias.agent.gru``: for R runs, each with its own weights and its own batch (``--batch``
observations sampled from a random walk's, as a replay batch), the forward of each run's trie
one after the other (R loops, today) against one loop over the depths whose every call does
all R runs: each depth's nodes padded to the largest run's count, the products batched over
the runs' weights (``torch.baddbmm``). Prints CPU ms per run of each and the ratio, and checks
that the lockstep states equal each run's own (to float rounding: a batched product sums in
its own order). Beside them, the bound of lockstep (as ``lockstep_ceiling.py`` takes it for a
whole update): one loop over the trie of all R batches, each run's tokens moved to ids of its
own so that no node is shared across runs, with one set of weights (``mm``, no padding).
Not a feature: nothing in vias steps runs in lockstep yet.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from gru_floor import best_ms  # a script beside this one

from vias.agent import Tokenizer
from vias.agent.gru import PrefixTrie, _forward_steps
from vias.train.config import RunConfig


def walk_observations(task: str, steps: int = 6000) -> list[np.ndarray]:
    config = RunConfig(task=task)
    env = config.make_env("train")
    tokenizer = Tokenizer(env.vocabulary_words(), max_len=config.agent.max_tokens)
    rng = np.random.default_rng(0)
    observation, info = env.reset(seed=0)
    seen = []
    for _ in range(steps):
        seen.append(np.array(tokenizer.encode(observation), dtype=np.int64))
        action = info["admissible"][int(rng.integers(len(info["admissible"])))]
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            observation, info = env.reset()
    return seen


def trie_of(sequences: list[np.ndarray]) -> PrefixTrie:
    lengths = torch.tensor([len(s) for s in sequences])
    tokens = torch.zeros(len(sequences), int(lengths.max()), dtype=torch.long)
    for row, sequence in enumerate(sequences):
        tokens[row, : len(sequence)] = torch.tensor(sequence)
    return PrefixTrie.from_tokens(tokens, lengths)


def padded_layout(gis: list[torch.Tensor], tries: list[PrefixTrie]):
    """Every run's input terms and parents in one [R, sum of widths, ...] layout: depth t holds
    ``max_r sizes_r[t]`` rows per run; a padded row's parent is row 0 (its state is computed
    and never read). Returns gi, parent, the widths and each depth's first row."""
    runs, three_h = len(tries), gis[0].shape[1]
    depth = max(len(trie.sizes) for trie in tries)
    width = [max(trie.sizes[t] if t < len(trie.sizes) else 0 for trie in tries)
             for t in range(depth)]
    gi = torch.zeros(runs, sum(width), three_h)
    parent = torch.zeros(runs, sum(width), dtype=torch.long)
    starts = np.concatenate([[0], np.cumsum(width)])
    for r, trie in enumerate(tries):
        offsets = np.concatenate([[0], np.cumsum(trie.sizes)])
        for t, size in enumerate(trie.sizes):
            gi[r, starts[t] : starts[t] + size] = gis[r][offsets[t] : offsets[t] + size]
            parent[r, starts[t] : starts[t] + size] = trie.parent[offsets[t] : offsets[t] + size]
    return gi, parent, width, starts


def lockstep_steps(gi: torch.Tensor, parent: torch.Tensor, width: list[int],
                   w_hh: torch.Tensor, b_hn: torch.Tensor) -> torch.Tensor:
    """h of every row of the padded layout, all runs in one loop over the depths (what a
    lockstep trainer would pay a step; the layout would come from its trie builder).
    w_hh [R, 3H, H]; b_hn [R, H]."""
    runs, rows, hidden = gi.shape[0], gi.shape[1], w_hh.shape[2]
    w_rz_t = w_hh[:, : 2 * hidden].transpose(1, 2)  # [R, H, 2H]
    w_n_t = w_hh[:, 2 * hidden :].transpose(1, 2)  # [R, H, H]
    out, hp = torch.empty(runs, rows, hidden), torch.zeros(runs, rows, hidden)
    rz, gh_n, cand = (torch.empty(runs, rows, k * hidden) for k in (2, 1, 1))
    views = zip(*(x.split(width, 1) for x in (gi[..., : 2 * hidden], gi[..., 2 * hidden :],
                                               parent, hp, rz, gh_n, cand, out)), strict=True)
    before, bias_n = None, b_hn.unsqueeze(1)
    for gi_rz_t, gi_n_t, parent_t, hp_t, rz_t, gh_n_t, n_t, out_t in views:
        if before is not None:
            torch.gather(before, 1, parent_t.unsqueeze(2).expand(-1, -1, hidden), out=hp_t)
        torch.baddbmm(gi_rz_t, hp_t, w_rz_t, out=rz_t)
        rz_t.sigmoid_()
        torch.baddbmm(bias_n, hp_t, w_n_t, out=gh_n_t)
        torch.addcmul(gi_n_t, rz_t[..., :hidden], gh_n_t, out=n_t)
        n_t.tanh_()
        torch.lerp(n_t, hp_t, rz_t[..., hidden:], out=out_t)
        before = out_t
    return out


def lockstep_forward(gis: list[torch.Tensor], w_hh: torch.Tensor, b_hn: torch.Tensor,
                     tries: list[PrefixTrie]) -> list[torch.Tensor]:
    """h of every node of each run's trie (gis[r]: [N_r, 3H]), computed in lockstep."""
    gi, parent, width, starts = padded_layout(gis, tries)
    out = lockstep_steps(gi, parent, width, w_hh, b_hn)
    return [out[r, torch.cat([torch.arange(starts[t], starts[t] + size)
                              for t, size in enumerate(trie.sizes)])]
            for r, trie in enumerate(tries)]


def compare(runs: int, observations, batch: int, hidden: int, rng, generator,
            repeats: int) -> tuple[float, float, float, float]:
    """Best CPU ms of R separate loops, of one lockstep loop and of one loop over all runs'
    nodes with one set of weights (the bound of lockstep), and the padding's share."""
    batches = [[observations[i] for i in rng.integers(len(observations), size=batch)]
               for _ in range(runs)]
    tries = [trie_of(sequences) for sequences in batches]
    gis = [torch.randn(t.n_nodes, 3 * hidden, generator=generator) for t in tries]
    w_hh = 0.1 * torch.randn(runs, 3 * hidden, hidden, generator=generator)
    b_hn = torch.randn(runs, hidden, generator=generator)
    own = [_forward_steps(gis[r], w_hh[r], b_hn[r], tries[r])[0] for r in range(runs)]
    together = lockstep_forward(gis, w_hh, b_hn, tries)
    assert all(torch.allclose(a, b, atol=1e-5) for a, b in zip(own, together, strict=True))
    gi, parent, width, _ = padded_layout(gis, tries)
    separate = best_ms(lambda: [_forward_steps(gis[r], w_hh[r], b_hn[r], tries[r])
                                for r in range(runs)], repeats)
    lockstep = best_ms(lambda: lockstep_steps(gi, parent, width, w_hh, b_hn), repeats)
    # the bound: every run's sequences moved to tokens of its own, one trie, one set of weights
    shift = 1 + max(int(s.max()) for s in observations)
    pooled = trie_of([s + run * shift for run, sequences in enumerate(batches) for s in sequences])
    assert pooled.n_nodes == sum(t.n_nodes for t in tries)  # no node is shared across runs
    gi_pooled = torch.randn(pooled.n_nodes, 3 * hidden, generator=generator)
    bound = best_ms(lambda: _forward_steps(gi_pooled, w_hh[0], b_hn[0], pooled), repeats)
    padding = runs * sum(width) / sum(t.n_nodes for t in tries) - 1
    return separate, lockstep, bound, padding


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--runs", default="1,2,5,10")
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    torch.set_num_threads(1)
    hidden = RunConfig(task=args.task).agent.hidden_size
    observations = walk_observations(args.task)
    rng = np.random.default_rng(1)
    generator = torch.Generator().manual_seed(0)
    print(f"{args.task}: the GRU forward of one replay batch of {args.batch} per run, H = "
          f"{hidden}; best CPU ms of {args.repeats}")
    print(f"   {'runs':>4} {'one loop each':>14} {'lockstep':>10} {'per run':>9} {'ratio':>7}"
          f" {'padding':>8} {'bound':>8} {'ratio':>7}")
    for runs in (int(r) for r in args.runs.split(",")):
        separate, lockstep, bound, padding = compare(runs, observations, args.batch, hidden,
                                                     rng, generator, args.repeats)
        print(f"   {runs:4d} {separate:14.2f} {lockstep:10.2f} {lockstep / runs:9.2f} "
              f"x{separate / lockstep:6.2f} {padding:7.0%} {bound:8.2f} x{separate / bound:6.2f}")

if __name__ == "__main__":
    main()
