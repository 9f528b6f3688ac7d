"""A single-layer GRU over the prefix trie of a batch of token sequences, with a hand-written
backward pass.

Observations of a task share long prefixes (goal, room, objects come first) and a batch
often holds the same observation several times. The state after a prefix depends on the
prefix alone, so each distinct prefix (a node of the trie of the batch's sequences) is
computed once: its previous state is its parent node's, and in the backward a node's
gradient is the sum of its children's (plus its own output's, for the sequences that end
there). Identical sequences end at the same node.

Why not ``nn.GRU`` for training: on a CPU, autograd through ``nn.GRU`` records every
time step's cell as separate small ops and its backward is about 3x its forward. Here
the backward through time does one matrix product per step; everything that does not
depend on the previous step (gate derivatives, the input projections, the weight
gradients) is computed for all steps at once. The maths is PyTorch's GRU, so the
parameters are those of an ``nn.GRU`` (tests check outputs and gradients against it):

    r = sigmoid(W_ir x + b_ir + W_hr h + b_hr)
    z = sigmoid(W_iz x + b_iz + W_hz h + b_hz)
    n = tanh(W_in x + b_in + r * (W_hn h + b_hn))
    h' = (1 - z) * n + z * h

Nodes are stored depth-major (all nodes of depth 0, then of depth 1, ...), so step t is one
contiguous block, and the result is the state at each sequence's last node. The caller
gives the input terms ``gi = W_i x + b_i + [b_hr, b_hz, 0]`` of every node's token; see
``TDQNNetwork.encode`` for how those come from a vocabulary table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class PrefixTrie:
    """The distinct prefixes of a batch of sequences, depth-major.

    Node j of depth t stands for a prefix of length t + 1; depth t holds ``sizes[t]`` nodes,
    after the ``sum(sizes[:t])`` of the depths before it. Within a depth, nodes are in the
    lexicographic order of their prefixes, so the parents of one depth's nodes are in
    non-decreasing order.
    """

    sizes: list[int]  # [T] nodes of each depth
    parent: torch.Tensor  # [N] index of each node's parent within the depth before (0 at depth 0)
    token_index: torch.Tensor  # [N] flat index into the [B, width] tokens of each node's token
    last_index: torch.Tensor  # [B] node of each sequence's last token (original row order)

    @staticmethod
    def from_tokens(tokens: torch.Tensor, lengths: torch.Tensor) -> PrefixTrie:
        """The trie of padded sequences [B, width] with the given lengths (each >= 1)."""
        ids = tokens.cpu().numpy()
        n_rows, width = ids.shape
        lens = lengths.cpu().numpy().astype(np.int64)
        steps = int(lens.max()) if n_rows else 0
        real = np.arange(steps) < lens[:, None]  # [B, T]
        # shifted by one so that no real token equals the padding: a sequence then sorts
        # just before its extensions, and a mismatch marks where a prefix ends
        key = np.where(real, ids[:, :steps] + 1, 0)
        order = np.lexsort(key.T[::-1])  # rows in lexicographic order
        key, real = key[order], real[order]
        same = key[1:] == key[:-1]
        common = np.where(same.all(1), steps, same.argmin(1))  # with the row before
        common = np.concatenate([[0], common]) if n_rows else common
        # (depth, sorted row) starts a new node where the row leaves the one before it
        new = (real & (np.arange(steps) >= common[:, None])).T  # [T, B]
        sizes = new.sum(1)
        local = np.cumsum(new, 1) - 1  # [T, B] node of each sorted row within its depth
        depth, row = np.nonzero(new)  # depth-major, then lexicographic
        parent = np.where(depth > 0, local[np.maximum(depth - 1, 0), row], 0)
        offsets = np.cumsum(sizes) - sizes
        ends = lens[order] - 1
        last_sorted = offsets[ends] + local[ends, np.arange(n_rows)]
        last = np.empty(n_rows, dtype=np.int64)
        last[order] = last_sorted
        return PrefixTrie(
            sizes.tolist(),
            torch.from_numpy(parent),
            torch.from_numpy(order[row] * width + depth),
            torch.from_numpy(last),
        )

    @property
    def n_nodes(self) -> int:
        return len(self.token_index)

    def to(self, device: torch.device) -> PrefixTrie:
        return PrefixTrie(self.sizes, self.parent.to(device), self.token_index.to(device),
                          self.last_index.to(device))


def _forward_steps(
    gi: torch.Tensor, w_hh: torch.Tensor, b_hn: torch.Tensor, trie: PrefixTrie
) -> tuple[torch.Tensor, ...]:
    """Run the recurrence over the trie's nodes; returns the buffers the backward needs.

    Per step: one gather of the parents' states, two matrix products that add their bias
    (r and z: the input term; n: b_hn) and four elementwise ops; every per-step view is made
    up front with ``split`` (slicing inside the loop costs as much as the arithmetic here).
    Returns h of every node, its parent's h (0 at depth 0), W_hn h_parent + b_hn, the r and
    z gates and n.
    """
    n_nodes, three_h = gi.shape
    hidden = three_h // 3
    sizes = trie.sizes
    out = gi.new_empty(n_nodes, hidden)  # h of every node
    hp = gi.new_empty(n_nodes, hidden)  # h of its parent
    rz = gi.new_empty(n_nodes, 2 * hidden)  # r and z gates
    gh_n = gi.new_empty(n_nodes, hidden)  # W_hn h_parent + b_hn
    cand = gi.new_empty(n_nodes, hidden)  # candidate n
    w_rz_t, w_n_t = w_hh[: 2 * hidden].t(), w_hh[2 * hidden :].t()
    views = zip(
        gi[:, : 2 * hidden].split(sizes),
        gi[:, 2 * hidden :].split(sizes),
        trie.parent.split(sizes),
        hp.split(sizes),
        rz.split(sizes),
        gh_n.split(sizes),
        cand.split(sizes),
        out.split(sizes),
        strict=True,
    )
    h_before = None
    for gi_rz_t, gi_n_t, parent_t, hp_t, rz_t, gh_n_t, n_t, out_t in views:
        if h_before is None:
            hp_t.zero_()
        else:
            torch.index_select(h_before, 0, parent_t, out=hp_t)
        torch.addmm(gi_rz_t, hp_t, w_rz_t, out=rz_t)
        rz_t.sigmoid_()  # r, z
        torch.addmm(b_hn, hp_t, w_n_t, out=gh_n_t)
        torch.addcmul(gi_n_t, rz_t[:, :hidden], gh_n_t, out=n_t)
        n_t.tanh_()  # n
        torch.lerp(n_t, hp_t, rz_t[:, hidden:], out=out_t)  # h' = n + z (h - n)
        h_before = out_t
    return out, hp, gh_n, rz, cand


def _backward_steps(dh: torch.Tensor, coeff: torch.Tensor, z: torch.Tensor, w_hh: torch.Tensor,
                    trie: PrefixTrie) -> torch.Tensor:
    """Backpropagation through the trie, deepest step first: returns dL/d(W_hh h_parent +
    b_hh) of every node [N, 3H]. ``dh`` [N, H] holds each node's own output gradient and
    receives, per step, its children's gradients through their h_parent (in place)."""
    n_nodes, hidden = z.shape
    sizes = trie.sizes
    dgh = dh.new_empty(n_nodes, 3 * hidden)
    to_parent = dh.new_empty(n_nodes, hidden)  # dL/dh_parent through each node
    dh_s = dh.split(sizes)
    dgh_s = dgh.view(n_nodes, 3, hidden).split(sizes)
    dgh_flat_s = dgh.split(sizes)
    coeff_s = coeff.view(n_nodes, 3, hidden).split(sizes)
    z_s = z.split(sizes)
    parent_s = trie.parent.split(sizes)
    to_parent_s = to_parent.split(sizes)
    for t in range(len(sizes) - 1, -1, -1):
        dh_t = dh_s[t]
        torch.mul(coeff_s[t], dh_t.unsqueeze(1), out=dgh_s[t])
        if t > 0:
            up = to_parent_s[t]
            torch.mm(dgh_flat_s[t], w_hh, out=up)
            up.addcmul_(dh_t, z_s[t])
            dh_s[t - 1].index_add_(0, parent_s[t], up)  # a node: the sum of its children
    return dgh


_aten = torch.ops.aten


class _TrieGRU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, gi, w_hh, b_hn, trie):
        out, hp, gh_n, rz, cand = _forward_steps(gi, w_hh, b_hn, trie)
        n_nodes, hidden = out.shape
        r, z = rz[:, :hidden], rz[:, hidden:]
        # Gate derivatives for all nodes at once. With dh the gradient of a node's h:
        #   d n_pre = dh (1 - z)(1 - n^2) = dh a,   d r_pre = d n_pre gh_n r (1 - r),
        #   d z_pre = dh (h_parent - n) z (1 - z),  so d(W_hh h_parent) = dh * coeff per block
        a = _aten.tanh_backward(1 - z, cand)
        coeff = gi.new_empty(n_nodes, 3 * hidden)
        _aten.sigmoid_backward.grad_input(a * gh_n, r, grad_input=coeff[:, :hidden])
        _aten.sigmoid_backward.grad_input(hp - cand, z, grad_input=coeff[:, hidden : 2 * hidden])
        torch.mul(a, r, out=coeff[:, 2 * hidden :])
        ctx.save_for_backward(w_hh, z, a, coeff, hp)  # z: a strided view of rz, not copied
        ctx.trie = trie
        return out.index_select(0, trie.last_index)

    @staticmethod
    def backward(ctx, grad_last):
        w_hh, z, a, coeff, hp = ctx.saved_tensors
        trie: PrefixTrie = ctx.trie
        n_nodes, hidden = z.shape
        dh = grad_last.new_zeros(n_nodes, hidden)  # total dL/dh per node
        dh.index_add_(0, trie.last_index, grad_last)  # identical sequences: one node
        dgh = _backward_steps(dh, coeff, z, w_hh, trie)
        grad_w_hh = dgh.t().mm(hp)
        grad_b_hn = dgh[:, 2 * hidden :].sum(0)
        torch.mul(dh, a, out=dgh[:, 2 * hidden :])  # d gi: the input's n-term is not scaled by r
        return dgh, grad_w_hh, grad_b_hn, None


def trie_gru(
    gi: torch.Tensor, w_hh: torch.Tensor, b_hn: torch.Tensor, trie: PrefixTrie
) -> torch.Tensor:
    """Final hidden state of each sequence [B, H], in the batch's row order.

    gi: [N, 3H] input terms of the trie's nodes (the token at ``trie.token_index``), gate
        order r, z, n as in ``nn.GRU``: ``W_i x + b_i + [b_hr, b_hz, 0]`` (the recurrent r
        and z biases only ever add to the input term, so the caller folds them in).
    w_hh: [3H, H] = ``nn.GRU.weight_hh_l0``; b_hn: [H], the n-gate part of ``bias_hh_l0``.
    """
    if torch.is_grad_enabled() and (gi.requires_grad or w_hh.requires_grad or b_hn.requires_grad):
        return _TrieGRU.apply(gi, w_hh, b_hn, trie)
    out = _forward_steps(gi, w_hh, b_hn, trie)[0]
    return out.index_select(0, trie.last_index)
