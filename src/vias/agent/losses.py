"""The loss terms of TDQN + VIAS, each per transition ([B]) so the learner can weight them.

Per-head TD (as TDQN, ``td_fit="heads"``): the target y of an action is applied to every
head the action uses, not only to their mean; ``td_fit="action"`` fits the mean Q(o, a).
The VAS and VIS terms fit the critic's f to Q(o, a) (``critic_fit="action"``) or to each
used head (``critic_fit="heads"``).

    y = r + gamma * (1 - terminated) * max_{a' admissible in o'} Q_target(o', a')   # Eq. 5
    TD term:  mean over used heads h of Huber(Q_h(o, a) - y)
    VAS term: (f - Q(o, a))^2 / 2, only where f is known                             # Eq. 4
              (or the mean of it over every admissible action of o the critic answered)
    VIS loss: (f - Q(o, a))^2                                                        # Eq. 3

Eq. 4, Q <- Q + alpha TD + beta (f - Q), is one gradient step of
Huber(TD) + lambda (f - Q)^2 / 2 with lambda = beta / alpha: inside Huber's quadratic zone
(|TD| < delta) it is (TD^2 + lambda (f - Q)^2) / 2, the form TD + lambda (f - Q)^2 up to the
common factor 1/2 that makes the update read exactly as Eq. 4.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from vias.agent.network import Heads, action_values


def masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over the used heads of each row: [M, 3] x [M, 3] bool -> [M]."""
    return torch.where(mask, values, torch.zeros((), dtype=values.dtype)).sum(1) / mask.sum(1)


def max_per_row(values: torch.Tensor, rows: torch.Tensor, n_rows: int) -> torch.Tensor:
    """max of ``values`` over the entries of each row; 0 for a row with no entries."""
    out = values.new_full((n_rows,), -torch.inf)
    out.scatter_reduce_(0, rows, values, reduce="amax", include_self=True)
    has_entries = torch.bincount(rows, minlength=n_rows) > 0
    return torch.where(has_entries, out, torch.zeros((), dtype=out.dtype))


def td_targets(
    next_heads: Heads,
    next_state_index: torch.Tensor,
    next_row: torch.Tensor,
    next_actions: torch.Tensor,
    arity: torch.Tensor,
    rewards: torch.Tensor,
    terminated: torch.Tensor,
    gamma: float,
    selector_heads: Heads | None = None,
    bootstrap_steps: torch.Tensor | None = None,
) -> torch.Tensor:
    """y = r + gamma (1 - terminated) max_{a'} Q_target(o', a') over the admissible a' only. [B]

    next_heads: target-network heads of the distinct o'; next_state_index: [M] row of
    next_heads of each admissible next action; next_row: [M] its transition; next_actions [M, 3].
    Only ``terminated`` stops the bootstrap: a truncated episode's o' is bootstrapped.
    A transition with no admissible next action bootstraps 0.
    With ``selector_heads`` (the online network's heads of the same o'), Double DQN:
    y = r + gamma Q_target(o', argmax_a' Q_online(o', a')), the larger target value on ties.
    With ``bootstrap_steps`` [B] (multi-step transitions: r is a discounted sum of k rewards,
    o' is k steps on), gamma^k takes the place of gamma.
    """
    q_next = action_values(next_heads, next_state_index, next_actions, arity)
    if selector_heads is not None:
        q_select = action_values(selector_heads, next_state_index, next_actions, arity)
        chosen = q_select == max_per_row(q_select, next_row, len(rewards))[next_row]
        q_next = torch.where(chosen, q_next, torch.full((), -torch.inf, dtype=q_next.dtype))
    best = max_per_row(q_next, next_row, len(rewards))
    if bootstrap_steps is not None:
        discount = torch.pow(torch.tensor(gamma, dtype=rewards.dtype, device=rewards.device),
                             bootstrap_steps)
        return rewards + discount * (1.0 - terminated) * best  # Eq. 5 over k steps
    return rewards + gamma * (1.0 - terminated) * best  # Eq. 5 (target part)


def td_loss(
    head_q: torch.Tensor, mask: torch.Tensor, y: torch.Tensor, delta: float,
    fit: str = "heads",
) -> torch.Tensor:
    """Huber loss against the target y [B]: the mean over the used heads of each head's loss
    (``fit="heads"``, TDQN), or the loss of the action value Q(o, a) = mean of the used heads
    (``fit="action"``, the quantity VIS and VAS fit with ``critic_fit="action"``)."""
    if fit == "action":
        return F.huber_loss(masked_mean(head_q, mask), y, reduction="none", delta=delta)
    per_head = F.huber_loss(head_q, y.unsqueeze(1).expand_as(head_q), reduction="none", delta=delta)
    return masked_mean(per_head, mask)


def critic_error(head_q: torch.Tensor, mask: torch.Tensor, f: torch.Tensor, fit: str):
    """(f - Q)^2 per transition [B]: of the action value Q(o, a) = mean of the used heads
    (``fit="action"``), or the mean over used heads of (f - Q_h)^2 (``fit="heads"``)."""
    if fit == "action":
        q = masked_mean(head_q, mask)
        return (f - q) ** 2
    return masked_mean((f.unsqueeze(1) - head_q) ** 2, mask)


def vas_loss(
    head_q: torch.Tensor, mask: torch.Tensor, f: torch.Tensor, fit: str = "action",
    pair_weight: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(f - Q)^2 / 2 where f is known, exactly 0 (value and gradient) where f is NaN; times
    ``pair_weight`` (the critic's weight on each pair, ``vias.methods.evidence``) when given.

    Returns the per-transition term [B] and the bool mask of known f [B].
    """
    known = ~torch.isnan(f)
    f_safe = torch.where(known, f, torch.zeros((), dtype=f.dtype))  # NaN must not reach autograd
    term = 0.5 * critic_error(head_q, mask, f_safe, fit)
    if pair_weight is not None:
        term = pair_weight * term
    return torch.where(known, term, torch.zeros((), dtype=term.dtype)), known


def vas_loss_admissible(
    adm_q: torch.Tensor, adm_mask: torch.Tensor, adm_f: torch.Tensor, adm_row: torch.Tensor,
    n_rows: int, fit: str = "action", pair_weight: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The VAS term over every admissible action of o that the query answered: per transition,
    the mean of w (f - Q(o, a'))^2 / 2 over its a' with a known f (w = 1 without
    ``pair_weight``); 0 where none is known.

    adm_q, adm_mask: head values of the admissible actions [K, 3]; adm_f [K]; adm_row [K]
    their transition. Returns the term [n_rows] and the bool mask of rows with a known f.
    """
    term, known = vas_loss(adm_q, adm_mask, adm_f, fit, pair_weight)
    total = term.new_zeros(n_rows).index_add(0, adm_row, term)
    count = torch.zeros(n_rows, dtype=term.dtype, device=term.device).index_add(
        0, adm_row, known.to(term.dtype))
    has = count > 0
    return torch.where(has, total / count.clamp(min=1), torch.zeros((), dtype=term.dtype)), has


def vas_weights(
    f: torch.Tensor, y: torch.Tensor, lam: float, schedule: str, tolerance: float
) -> torch.Tensor:
    """Per-transition weight of the VAS term [B] (zero where f is unknown does not matter:
    the term itself is zero there).

    ``constant``: lambda. ``adaptive``: lambda * exp(-|f - y| / tolerance), with y the TD
    target r + gamma max Q_target(o', a'), what the agent has learned from rewards: the
    critic keeps its weight where it agrees with the agent's bootstrapped return and fades
    where they disagree, so a wrong critic stops pulling Q away from what rewards say.
    """
    if schedule == "constant":
        return torch.full_like(y, lam)
    gap = (torch.nan_to_num(f) - y).abs()
    return lam * torch.exp(-gap / tolerance)


def vis_loss(
    head_q: torch.Tensor, mask: torch.Tensor, f: torch.Tensor, fit: str = "action",
    pair_weight: torch.Tensor | None = None,
) -> torch.Tensor:
    """Eq. 3: (f - Q(o, a))^2 for every pre-training pair; gradients reach every used head. [B]
    Times ``pair_weight`` when given (Eq. 3 kept during training, faded where the agent has
    its own evidence)."""
    error = critic_error(head_q, mask, f, fit)
    return error if pair_weight is None else pair_weight * error


def validity_loss(
    heads: Heads,
    state_index: torch.Tensor,
    adm_row: torch.Tensor,
    adm_actions: torch.Tensor,
    arity: torch.Tensor,
    n_rows: int,
) -> torch.Tensor:
    """TDQN's supervised validity loss: binary cross-entropy (heads read as logits) pushing up
    the templates that appear in o's admissible actions and the objects that appear in each
    slot, and down the others. Object id 0 ("no object") is left out. A scalar.

    state_index: [B] row of ``heads`` of each transition; adm_row [K], adm_actions [K, 3].
    """
    q_t = heads.template[state_index]
    q_0 = heads.arg0[state_index][:, 1:]
    q_1 = heads.arg1[state_index][:, 1:]
    k = arity[adm_actions[:, 0]]
    t_target = torch.zeros_like(q_t)
    t_target[adm_row, adm_actions[:, 0]] = 1.0
    o0_target = torch.zeros(n_rows, q_0.shape[1] + 1, dtype=q_t.dtype, device=q_t.device)
    o1_target = torch.zeros_like(o0_target)
    use0, use1 = k >= 1, k >= 2
    o0_target[adm_row[use0], adm_actions[use0, 1]] = 1.0
    o1_target[adm_row[use1], adm_actions[use1, 2]] = 1.0
    bce = F.binary_cross_entropy_with_logits
    return bce(q_t, t_target) + bce(q_0, o0_target[:, 1:]) + bce(q_1, o1_target[:, 1:])
