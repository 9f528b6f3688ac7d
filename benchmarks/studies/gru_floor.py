"""How much of the trie GRU's time is arithmetic, and how much the fixed cost of its steps?

    python benchmarks/studies/gru_floor.py [--task prepare-food] [--batch 64] [--repeats 40]
                                           [--script]

The trie GRU (``vias.agent.gru``) runs one Python step per depth of the batch's trie, each
a handful of torch calls. Each call has a fixed cost (Python, the dispatcher, allocating
views) that does not depend on the size of its tensors. Timing the same trie, the same
number of steps and calls, at the model's hidden size and at a tiny one separates the two:

    floor       the time at hidden size 4: the calls' fixed cost (the products are ~1,000x
                smaller), what a loop in C++ could at most remove
    arithmetic  the time at the model's hidden size less the floor

for the forward alone (targets, acting on batches) and the forward with the backward
(VIS and TD updates). Then the per-step products on their own: the forward's
[nodes x H] x [H x 2H] and the backward's [nodes x 3H] x [3H x H] at this trie's mean
nodes per step, against a large ``torch.mm`` in the same process (the machine's dense
rate): how far the products themselves are from the machine.

With ``--script``, 3.: the forward's loop and the backward's loop over the steps, as they are
and compiled with TorchScript (``torch.jit.script``: the same torch calls in the same order,
so the same bits, without Python between them), at the model's hidden size and at 4: how
much of the floor is Python's and how much the calls' own.

Data: ``--batch`` distinct observations of a uniform-random walk (seed 0, paper protocol),
words as tokens as the agent reads them. CPU time of this process, best of ``--repeats``
(other processes on the machine do not count; the best of many beats the load).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from vias.agent import Tokenizer
from vias.agent.gru import PrefixTrie, _backward_steps, _forward_steps, trie_gru
from vias.train.config import RunConfig


def observations(task: str, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``batch`` distinct observations of a random walk, padded tokens and lengths."""
    config = RunConfig(task=task)
    env = config.make_env("train")
    tokenizer = Tokenizer(env.vocabulary_words(), max_len=config.agent.max_tokens)
    rng = np.random.default_rng(0)
    seen: dict[str, np.ndarray] = {}
    observation, info = env.reset(seed=0)
    while len(seen) < 20 * batch:
        seen.setdefault(observation, tokenizer.encode(observation))
        action = info["admissible"][int(rng.integers(len(info["admissible"])))]
        observation, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            observation, info = env.reset()
    texts = sorted(seen)
    chosen = [seen[texts[i]] for i in rng.choice(len(texts), batch, replace=False)]
    lengths = torch.tensor([len(tokens) for tokens in chosen])
    padded = torch.zeros(batch, int(lengths.max()), dtype=torch.long)
    for row, tokens in enumerate(chosen):
        padded[row, : len(tokens)] = torch.from_numpy(np.array(tokens, dtype=np.int64))
    return padded, lengths


def best_ms(call, repeats: int) -> float:
    for _ in range(3):
        call()
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        call()
        best = min(best, time.process_time() - start)
    return 1000 * best


def gru_ms(trie: PrefixTrie, hidden: int, repeats: int) -> tuple[float, float]:
    """Best CPU ms of the forward (no gradients) and of forward + backward at ``hidden``."""
    generator = torch.Generator().manual_seed(0)
    gi = torch.randn(trie.n_nodes, 3 * hidden, generator=generator).requires_grad_()
    w_hh = (0.1 * torch.randn(3 * hidden, hidden, generator=generator)).requires_grad_()
    b_hn = torch.zeros(hidden, requires_grad=True)

    def forward():
        with torch.no_grad():
            _forward_steps(gi, w_hh, b_hn, trie)

    def forward_backward():
        trie_gru(gi, w_hh, b_hn, trie).sum().backward()

    return best_ms(forward, repeats), best_ms(forward_backward, repeats)


def scripted_loops():
    """The forward's and the backward's loops of ``vias.agent.gru``, compiled (imported
    only with ``--script``: TorchScript compiles when the function is defined)."""

    @torch.jit.script
    def forward_loop(gi_rz: list[torch.Tensor], gi_n: list[torch.Tensor],
                     parent: list[torch.Tensor], hp: list[torch.Tensor], rz: list[torch.Tensor],
                     gh_n: list[torch.Tensor], cand: list[torch.Tensor], out: list[torch.Tensor],
                     w_rz_t: torch.Tensor, w_n_t: torch.Tensor, b_hn: torch.Tensor, hidden: int):
        for t in range(len(out)):
            if t == 0:
                hp[0].zero_()
            else:
                torch.index_select(out[t - 1], 0, parent[t], out=hp[t])
            torch.addmm(gi_rz[t], hp[t], w_rz_t, out=rz[t])
            rz[t].sigmoid_()
            torch.addmm(b_hn, hp[t], w_n_t, out=gh_n[t])
            torch.addcmul(gi_n[t], rz[t][:, :hidden], gh_n[t], out=cand[t])
            cand[t].tanh_()
            torch.lerp(cand[t], hp[t], rz[t][:, hidden:], out=out[t])

    @torch.jit.script
    def backward_loop(dh: list[torch.Tensor], dgh: list[torch.Tensor],
                      dgh_flat: list[torch.Tensor], coeff: list[torch.Tensor],
                      z: list[torch.Tensor], parent: list[torch.Tensor],
                      to_parent: list[torch.Tensor], w_hh: torch.Tensor):
        for t in range(len(dh) - 1, -1, -1):
            torch.mul(coeff[t], dh[t].unsqueeze(1), out=dgh[t])
            if t > 0:
                torch.mm(dgh_flat[t], w_hh, out=to_parent[t])
                to_parent[t].addcmul_(dh[t], z[t])
                dh[t - 1].index_add_(0, parent[t], to_parent[t])

    return forward_loop, backward_loop


def loop_ms(trie: PrefixTrie, hidden: int, repeats: int, loops) -> dict[str, float]:
    """Best CPU ms of the forward's and the backward's loops, in Python (``gru.py``'s
    ``_forward_steps`` and ``_backward_steps``) and compiled; and whether the compiled ones
    give the same bits."""
    forward_loop, backward_loop = loops
    generator = torch.Generator().manual_seed(0)
    sizes, n = trie.sizes, trie.n_nodes
    gi = torch.randn(n, 3 * hidden, generator=generator)
    w_hh = 0.1 * torch.randn(3 * hidden, hidden, generator=generator)
    b_hn = torch.randn(hidden, generator=generator)

    def forward_compiled():
        buffers = [gi.new_empty(n, width) for width in (hidden, hidden, 2 * hidden, hidden,
                                                        hidden)]
        out, hp, rz, gh_n, cand = buffers
        forward_loop(list(gi[:, : 2 * hidden].split(sizes)), list(gi[:, 2 * hidden :].split(sizes)),
                     list(trie.parent.split(sizes)), list(hp.split(sizes)), list(rz.split(sizes)),
                     list(gh_n.split(sizes)), list(cand.split(sizes)), list(out.split(sizes)),
                     w_hh[: 2 * hidden].t(), w_hh[2 * hidden :].t(), b_hn, hidden)
        return out, hp, gh_n, rz, cand

    coeff = torch.randn(n, 3 * hidden, generator=generator)
    z, dh_start = torch.rand(n, hidden, generator=generator), torch.randn(n, hidden,
                                                                          generator=generator)

    def backward_python(dh):
        _backward_steps(dh, coeff, z, w_hh, trie)
        return dh

    def backward_compiled(dh):
        dgh, to_parent = gi.new_empty(n, 3 * hidden), gi.new_empty(n, hidden)
        backward_loop(list(dh.split(sizes)), list(dgh.view(n, 3, hidden).split(sizes)),
                      list(dgh.split(sizes)), list(coeff.view(n, 3, hidden).split(sizes)),
                      list(z.split(sizes)), list(trie.parent.split(sizes)),
                      list(to_parent.split(sizes)), w_hh)
        return dh

    same = (all(torch.equal(a, b) for a, b in zip(_forward_steps(gi, w_hh, b_hn, trie),
                                                    forward_compiled(), strict=True))
            and torch.equal(backward_python(dh_start.clone()), backward_compiled(dh_start.clone())))
    return {
        "forward, Python": best_ms(lambda: _forward_steps(gi, w_hh, b_hn, trie), repeats),
        "forward, TorchScript": best_ms(forward_compiled, repeats),
        "backward loop, Python": best_ms(lambda: backward_python(dh_start.clone()), repeats),
        "backward loop, TorchScript": best_ms(lambda: backward_compiled(dh_start.clone()),
                                              repeats),
        "same bits": same,
    }


def product_rate(rows: int, inner: int, outer: int, repeats: int) -> float:
    """Multiply-adds per CPU second of ``torch.mm`` [rows x inner] x [inner x outer]."""
    a, b = torch.randn(rows, inner), torch.randn(inner, outer)
    out = torch.empty(rows, outer)
    calls = max(1, 2_000_000 // (rows * inner * outer) + 1) * 20
    seconds = best_ms(lambda: [torch.mm(a, b, out=out) for _ in range(calls)], repeats) / 1000
    return rows * inner * outer * calls / seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="prepare-food")
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--script", action="store_true",
                        help="also the two loops compiled with TorchScript")
    args = parser.parse_args()
    torch.set_num_threads(1)
    hidden = RunConfig(task=args.task).agent.hidden_size

    tokens, lengths = observations(args.task, args.batch)
    trie = PrefixTrie.from_tokens(tokens, lengths)
    steps, per_step = len(trie.sizes), trie.n_nodes / len(trie.sizes)
    print(f"{args.task}: {args.batch} distinct observations, {int(lengths.sum()):,} token-steps, "
          f"{trie.n_nodes:,} trie nodes over {steps} steps ({per_step:.0f} nodes a step)")
    model = gru_ms(trie, hidden, args.repeats)
    floor = gru_ms(trie, 4, args.repeats)
    print(f"1. the trie GRU, best CPU ms of {args.repeats}:")
    print(f"   {'':<22} {'H = ' + str(hidden):>9} {'H = 4':>9} {'floor share':>12}")
    for name, at_model, at_floor in zip(("forward", "forward + backward"), model, floor,
                                        strict=True):
        print(f"   {name:<22} {at_model:9.2f} {at_floor:9.2f} {at_floor / at_model:11.0%}")
    print(f"   a step: forward {1000 * model[0] / steps:.0f} us, of which floor "
          f"{1000 * floor[0] / steps:.0f} us")

    rows = max(1, round(per_step))
    dense = product_rate(1024, 1024, 1024, 5)
    print(f"2. products, G multiply-adds per CPU second "
          f"(dense torch.mm 1024^3: {dense / 1e9:.1f}):")
    for name, shape in (("forward, r and z", (rows, hidden, 2 * hidden)),
                        ("forward, n", (rows, hidden, hidden)),
                        ("backward, to the parents", (rows, 3 * hidden, hidden))):
        rate = product_rate(*shape, args.repeats)
        print(f"   {name:<26} [{shape[0]} x {shape[1]}] x [{shape[1]} x {shape[2]}]: "
              f"{rate / 1e9:5.1f}  (dense / this: x{dense / rate:.1f})")
    if args.script:
        loops = scripted_loops()
        at_model, at_floor = (loop_ms(trie, width, args.repeats, loops) for width in (hidden, 4))
        print(f"3. the loops in Python and in TorchScript, best CPU ms of {args.repeats} "
              f"(the same bits: {at_model['same bits'] and at_floor['same bits']}):")
        print(f"   {'':<28} {'H = ' + str(hidden):>9} {'H = 4':>9}")
        for name in ("forward, Python", "forward, TorchScript", "backward loop, Python",
                     "backward loop, TorchScript"):
            print(f"   {name:<28} {at_model[name]:9.2f} {at_floor[name]:9.2f}")
        for part in ("forward", "backward loop"):
            gains = [at[f"{part}, Python"] / at[f"{part}, TorchScript"]
                     for at in (at_model, at_floor)]
            print(f"   {part}: TorchScript x{gains[0]:.2f} at H = {hidden}, "
                  f"x{gains[1]:.2f} at H = 4")


if __name__ == "__main__":
    main()
