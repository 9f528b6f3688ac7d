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
last token. The caller gives the input projections ``gi = W_i x + b_i`` of every packed
token; see ``TDQNNetwork`` for how those come from a vocabulary table.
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
    gi: torch.Tensor, w_hh: torch.Tensor, b_hh: torch.Tensor, layout: PackedLayout
) -> tuple[torch.Tensor, ...]:
    """Run the recurrence over packed inputs; returns the per-step buffers the backward needs."""
    n_packed, three_h = gi.shape
    hidden = three_h // 3
    out = gi.new_empty(n_packed, hidden)  # h_t of every packed (row, step)
    gh = gi.new_empty(n_packed, three_h)  # W_hh h_{t-1} + b_hh
    rz = gi.new_empty(n_packed, 2 * hidden)  # r and z gates
    cand = gi.new_empty(n_packed, hidden)  # candidate n
    w_hh_t = w_hh.t()
    h_prev = gi.new_zeros(layout.batch_sizes[0] if layout.batch_sizes else 0, hidden)
    prev_off = -1
    for n, off in zip(layout.batch_sizes, layout.offsets, strict=True):
        hp = h_prev[:n] if prev_off < 0 else out[prev_off : prev_off + n]
        gh_t = gh[off : off + n]
        torch.addmm(b_hh, hp, w_hh_t, out=gh_t)
        gi_t = gi[off : off + n]
        rz_t = rz[off : off + n]
        torch.add(gi_t[:, : 2 * hidden], gh_t[:, : 2 * hidden], out=rz_t)
        rz_t.sigmoid_()
        n_t = cand[off : off + n]
        torch.addcmul(gi_t[:, 2 * hidden :], rz_t[:, :hidden], gh_t[:, 2 * hidden :], out=n_t)
        n_t.tanh_()
        torch.addcmul(n_t, rz_t[:, hidden:], hp - n_t, out=out[off : off + n])  # h' = n + z(h-n)
        prev_off = off
    return out, gh, rz, cand


def _previous_hidden(out: torch.Tensor, layout: PackedLayout) -> torch.Tensor:
    """h_{t-1} for every packed position (zeros at t = 0)."""
    padded = torch.cat([out.new_zeros(1, out.shape[1]), out])
    return padded.index_select(0, layout.prev_index + 1)


class _PackedGRU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, gi, w_hh, b_hh, layout):
        out, gh, rz, cand = _forward_steps(gi, w_hh, b_hh, layout)
        hidden = w_hh.shape[1]
        hp = _previous_hidden(out, layout)
        r, z = rz[:, :hidden], rz[:, hidden:]
        # Gate derivatives, for all steps at once: d(h')/d(pre-activations) = dh' * coeff
        a = (1 - z) * (1 - cand * cand)  # dn_pre = dh * a
        coeff = torch.cat([a * gh[:, 2 * hidden :] * r * (1 - r), (hp - cand) * z * (1 - z), a * r], 1)
        ctx.save_for_backward(w_hh, z, a, coeff, hp)
        ctx.layout = layout
        return out.index_select(0, layout.last_index)

    @staticmethod
    def backward(ctx, grad_last):
        w_hh, z, a, coeff, hp = ctx.saved_tensors
        layout: PackedLayout = ctx.layout
        n_packed, hidden = z.shape
        dh = grad_last.new_zeros(n_packed, hidden)  # total dL/dh_t per packed position
        dh.index_copy_(0, layout.last_index, grad_last.contiguous())
        dgh = grad_last.new_empty(n_packed, 3 * hidden)  # dL/d(W_hh h_{t-1} + b_hh)
        steps = list(zip(layout.batch_sizes, layout.offsets, strict=True))
        for t in range(len(steps) - 1, -1, -1):
            n, off = steps[t]
            dh_t = dh[off : off + n]
            dgh_t = dgh[off : off + n]
            torch.mul(
                coeff[off : off + n].view(n, 3, hidden), dh_t.unsqueeze(1), out=dgh_t.view(n, 3, hidden)
            )
            if t > 0:
                prev_off = steps[t - 1][1]
                dh_prev = dh[prev_off : prev_off + n]  # rows 0..n-1 are the same sequences
                torch.mm(dgh_t, w_hh, out=dh_prev)
                dh_prev.addcmul_(dh_t, z[off : off + n])
        dgi = dgh.clone()
        dgi[:, 2 * hidden :] = dh * a  # the input's n-gate term is not scaled by r
        grad_w_hh = dgh.t().mm(hp)
        grad_b_hh = dgh.sum(0)
        return dgi, grad_w_hh, grad_b_hh, None


def packed_gru(
    gi: torch.Tensor, w_hh: torch.Tensor, b_hh: torch.Tensor, layout: PackedLayout
) -> torch.Tensor:
    """Final hidden state of each sequence, in the layout's sorted row order.

    gi: [N, 3H] input projections of the packed tokens (``layout.token_index`` order).
    w_hh: [3H, H], b_hh: [3H] as in ``nn.GRU`` (gate order r, z, n).
    """
    if torch.is_grad_enabled() and (gi.requires_grad or w_hh.requires_grad or b_hh.requires_grad):
        return _PackedGRU.apply(gi, w_hh, b_hh, layout)
    out, _, _, _ = _forward_steps(gi, w_hh, b_hh, layout)
    return out.index_select(0, layout.last_index)
