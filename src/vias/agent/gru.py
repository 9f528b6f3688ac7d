"""A single-layer GRU over packed token sequences, with a hand-written backward pass.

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

Sequences are processed packed (rows sorted by length, longest first, time-major), so a
padded step costs nothing, and the result is the hidden state after each sequence's own
last token. The caller gives the input terms ``gi = W_i x + b_i + [b_hr, b_hz, 0]`` of every
packed token; see ``TDQNNetwork.encode`` for how those come from a vocabulary table.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class PackedLayout:
    """Where each (row, step) of a batch of sequences sits in the packed time-major order.

    Rows are those of the batch after sorting by length, longest first (``order`` maps
    sorted position -> original row). Step t holds rows ``0..batch_sizes[t]-1``, stored at
    ``offsets[t] + row``.
    """

    order: torch.Tensor  # [B] original row of each sorted position
    batch_sizes: list[int]  # [T] number of sequences still running at step t
    offsets: list[int]  # [T] start of step t in packed order
    last_index: torch.Tensor  # [B] packed position of each sorted row's last token
    prev_index: torch.Tensor  # [N] packed position of the same row one step earlier, -1 at t=0
    token_index: torch.Tensor  # [N] flat index into the [B, T] padded token array

    @staticmethod
    def from_lengths(lengths: torch.Tensor, width: int) -> PackedLayout:
        """Layout for padded sequences of the given lengths (each >= 1) in a [B, width] array."""
        lengths = lengths.to(torch.long)
        sorted_lengths, order = torch.sort(lengths, descending=True, stable=True)
        steps = int(sorted_lengths[0]) if len(sorted_lengths) else 0
        # batch_sizes[t] = number of sequences longer than t
        batch_sizes_t = (sorted_lengths.unsqueeze(0) > torch.arange(steps).unsqueeze(1)).sum(1)
        batch_sizes = batch_sizes_t.tolist()
        offsets_t = torch.cumsum(batch_sizes_t, 0) - batch_sizes_t
        offsets = offsets_t.tolist()
        active = torch.arange(steps).unsqueeze(1) < sorted_lengths.unsqueeze(0)  # [T, B] sorted
        step_of = torch.arange(steps).unsqueeze(1).expand(steps, len(order))[active]  # [N]
        row_of = torch.arange(len(order)).unsqueeze(0).expand(steps, len(order))[active]
        token_index = order[row_of] * width + step_of
        prev_index = torch.where(
            step_of > 0, offsets_t[(step_of - 1).clamp(min=0)] + row_of, torch.full_like(row_of, -1)
        )
        last_index = offsets_t[sorted_lengths - 1] + torch.arange(len(order))
        return PackedLayout(order, batch_sizes, offsets, last_index, prev_index, token_index)


def _forward_steps(
    gi: torch.Tensor, w_hh: torch.Tensor, b_hn: torch.Tensor, layout: PackedLayout
) -> tuple[torch.Tensor, ...]:
    """Run the recurrence over packed inputs; returns the per-step buffers the backward needs.

    Per step: one matrix product and six elementwise ops; every per-step view is made up
    front with ``split`` (slicing inside the loop costs as much as the arithmetic here).
    Returns h_t, W_hh h_{t-1} (+ b_hn in the n block), the r and z gates and n, all packed.
    """
    n_packed, three_h = gi.shape
    hidden = three_h // 3
    sizes = layout.batch_sizes
    out = gi.new_empty(n_packed, hidden)  # h_t of every packed (row, step)
    gh = gi.new_empty(n_packed, three_h)  # W_hh h_{t-1}, then + b_hn in the n block
    rz = gi.new_empty(n_packed, 2 * hidden)  # r and z gates
    cand = gi.new_empty(n_packed, hidden)  # candidate n
    w_hh_t = w_hh.t()
    views = zip(
        gi[:, : 2 * hidden].split(sizes),
        gi[:, 2 * hidden :].split(sizes),
        gh.split(sizes),
        rz.split(sizes),
        cand.split(sizes),
        out.split(sizes),
        strict=True,
    )
    h_prev = gi.new_zeros(sizes[0] if sizes else 0, hidden)
    for gi_rz_t, gi_n_t, gh_t, rz_t, n_t, out_t in views:
        hp = h_prev[: out_t.shape[0]]
        torch.mm(hp, w_hh_t, out=gh_t)
        torch.add(gi_rz_t, gh_t[:, : 2 * hidden], out=rz_t)
        rz_t.sigmoid_()  # r, z
        gh_n_t = gh_t[:, 2 * hidden :].add_(b_hn)
        torch.addcmul(gi_n_t, rz_t[:, :hidden], gh_n_t, out=n_t)
        n_t.tanh_()  # n
        torch.lerp(n_t, hp, rz_t[:, hidden:], out=out_t)  # h' = n + z (h - n)
        h_prev = out_t
    return out, gh, rz, cand


def _previous_hidden(out: torch.Tensor, layout: PackedLayout) -> torch.Tensor:
    """h_{t-1} for every packed position (zeros at t = 0)."""
    padded = torch.cat([out.new_zeros(1, out.shape[1]), out])
    return padded.index_select(0, layout.prev_index + 1)


_aten = torch.ops.aten


class _PackedGRU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, gi, w_hh, b_hn, layout):
        out, gh, rz, cand = _forward_steps(gi, w_hh, b_hn, layout)
        n_packed, hidden = out.shape
        hp = _previous_hidden(out, layout)
        r, z = rz[:, :hidden], rz[:, hidden:]
        # Gate derivatives for all steps at once. With dh the gradient of h_t:
        #   d n_pre = dh (1 - z)(1 - n^2) = dh a,   d r_pre = d n_pre gh_n r (1 - r),
        #   d z_pre = dh (h_{t-1} - n) z (1 - z),  so d(W_hh h_{t-1}) = dh * coeff per block
        a = _aten.tanh_backward(1 - z, cand)
        coeff = gi.new_empty(n_packed, 3 * hidden)
        _aten.sigmoid_backward.grad_input(a * gh[:, 2 * hidden :], r, grad_input=coeff[:, :hidden])
        _aten.sigmoid_backward.grad_input(hp - cand, z, grad_input=coeff[:, hidden : 2 * hidden])
        torch.mul(a, r, out=coeff[:, 2 * hidden :])
        ctx.save_for_backward(w_hh, z, a, coeff, hp)  # z: a strided view of rz, not copied
        ctx.layout = layout
        return out.index_select(0, layout.last_index)

    @staticmethod
    def backward(ctx, grad_last):
        w_hh, z, a, coeff, hp = ctx.saved_tensors
        layout: PackedLayout = ctx.layout
        n_packed, hidden = z.shape
        sizes = layout.batch_sizes
        dh = grad_last.new_zeros(n_packed, hidden)  # total dL/dh_t per packed position
        dh.index_copy_(0, layout.last_index, grad_last.contiguous())
        dgh = grad_last.new_empty(n_packed, 3 * hidden)  # dL/d(W_hh h_{t-1} + b_hh)
        dh_s = dh.split(sizes)
        dgh_s = dgh.view(n_packed, 3, hidden).split(sizes)
        dgh_flat_s = dgh.split(sizes)
        coeff_s = coeff.view(n_packed, 3, hidden).split(sizes)
        z_s = z.split(sizes)
        for t in range(len(sizes) - 1, -1, -1):
            dh_t = dh_s[t]
            torch.mul(coeff_s[t], dh_t.unsqueeze(1), out=dgh_s[t])
            if t > 0:
                # rows 0..n-1 of step t-1 are the same sequences as step t
                dh_prev = dh_s[t - 1][: sizes[t]]
                torch.mm(dgh_flat_s[t], w_hh, out=dh_prev)
                dh_prev.addcmul_(dh_t, z_s[t])
        grad_w_hh = dgh.t().mm(hp)
        grad_b_hn = dgh[:, 2 * hidden :].sum(0)
        torch.mul(dh, a, out=dgh[:, 2 * hidden :])  # d gi: the input's n-term is not scaled by r
        return dgh, grad_w_hh, grad_b_hn, None


def packed_gru(
    gi: torch.Tensor, w_hh: torch.Tensor, b_hn: torch.Tensor, layout: PackedLayout
) -> torch.Tensor:
    """Final hidden state of each sequence, in the layout's sorted row order.

    gi: [N, 3H] input terms of the packed tokens (``layout.token_index`` order), gate order
        r, z, n as in ``nn.GRU``: ``W_i x + b_i + [b_hr, b_hz, 0]`` (the recurrent r and z
        biases only ever add to the input term, so the caller folds them in).
    w_hh: [3H, H] = ``nn.GRU.weight_hh_l0``; b_hn: [H], the n-gate part of ``bias_hh_l0``.
    """
    if torch.is_grad_enabled() and (gi.requires_grad or w_hh.requires_grad or b_hn.requires_grad):
        return _PackedGRU.apply(gi, w_hh, b_hn, layout)
    out = _forward_steps(gi, w_hh, b_hn, layout)[0]
    return out.index_select(0, layout.last_index)
