"""TD targets (termination, admissible-only max), VAS/VIS terms and the validity loss."""

from __future__ import annotations

import math

import torch
from agent_testlib import ARITY

from vias.agent import losses
from vias.agent.network import Heads, arity_tensor

ARITY_T = arity_tensor(ARITY)


def constant_heads(n_rows=1, big_template=None, big_object=None) -> Heads:
    t = torch.tensor([[0.1, 0.2, 0.3, 0.4, 0.5]]).repeat(n_rows, 1)
    o = torch.linspace(0.0, 0.8, 9).repeat(n_rows, 1)
    if big_template is not None:
        t[:, big_template] = 1e6
    if big_object is not None:
        o[:, big_object] = 1e6
    return Heads(t, o, o.clone())


def targets(heads, next_actions, rewards, terminated, gamma=0.9, next_row=None):
    next_actions = torch.tensor(next_actions)
    rows = torch.zeros(len(next_actions), dtype=torch.long) if next_row is None else next_row
    return losses.td_targets(
        heads,
        rows,
        rows,
        next_actions,
        ARITY_T,
        torch.tensor(rewards),
        torch.tensor(terminated),
        gamma,
    )


def test_terminated_zeroes_bootstrap_truncated_does_not():
    heads = constant_heads()
    acts = [[2, 0, 0], [0, 3, 0]]  # Q = 0.3 (arity 0), (0.1 + 0.3) / 2 = 0.2
    assert targets(heads, acts, [1.0], [1.0]).item() == 1.0
    # not terminated (e.g. cut at the step limit): r + gamma * max Q
    assert math.isclose(targets(heads, acts, [0.0], [0.0]).item(), 0.9 * 0.3, rel_tol=1e-6)


def test_max_only_over_admissible_next_actions():
    # template 4 and object 8 hold a huge value but are not in the admissible list
    heads = constant_heads(big_template=4, big_object=8)
    acts = [[1, 2, 3], [3, 5, 0]]  # (0.2 + 0.2 + 0.3) / 3, (0.4 + 0.5) / 2
    y = targets(heads, acts, [0.0], [0.0], gamma=1.0).item()
    assert math.isclose(y, 0.45, rel_tol=1e-6)


def test_max_is_per_transition_and_empty_admissible_bootstraps_zero():
    heads = constant_heads(n_rows=3)
    acts = [[2, 0, 0], [0, 8, 0], [4, 8, 8]]
    rows = torch.tensor([0, 0, 2])  # transition 1 has no admissible next action
    y = targets(heads, acts, [0.0, 0.5, 0.0], [0.0, 0.0, 0.0], gamma=1.0, next_row=rows)
    torch.testing.assert_close(y, torch.tensor([0.45, 0.5, (0.5 + 0.8 + 0.8) / 3]))


def test_double_q_values_the_online_networks_choice_with_the_target_network():
    target = constant_heads()
    acts = torch.tensor([[2, 0, 0], [3, 8, 0], [0, 3, 0]])  # target Q: 0.3, 0.6, 0.2
    online = constant_heads(big_template=2)  # online prefers template 2 ([2, 0, 0])
    rows = torch.zeros(3, dtype=torch.long)

    def y(selector, terminated=0.0):
        return losses.td_targets(target, rows, rows, acts, ARITY_T, torch.tensor([0.0]),
                                 torch.tensor([terminated]), 0.9, selector).item()

    assert math.isclose(y(None), 0.9 * 0.6, rel_tol=1e-6)  # DQN: max of the target, 0.6
    assert math.isclose(y(online), 0.9 * 0.3, rel_tol=1e-6)  # Double DQN: target Q of a*
    assert y(online, terminated=1.0) == 0.0
    # the same network as selector gives back the plain max
    assert math.isclose(y(target), 0.9 * 0.6, rel_tol=1e-6)


def test_td_loss_is_per_head_huber():
    head_q = torch.tensor([[0.5, 9.0, 7.0], [2.0, 1.0, 0.0]])
    mask = torch.tensor([[True, False, False], [True, True, True]])
    y = torch.tensor([0.0, 1.0])
    got = losses.td_loss(head_q, mask, y, delta=1.0)
    # row 0: only the template head, 0.5 * 0.5^2; row 1: (0.5, 0, 0.5) -> mean 1/3
    torch.testing.assert_close(got, torch.tensor([0.125, 1 / 3]))


def test_td_loss_on_the_action_value():
    head_q = torch.tensor([[0.5, 9.0, 7.0], [2.0, 1.0, 0.0], [3.0, 0.0, 0.0]])
    mask = torch.tensor([[True, False, False], [True, True, True], [True, True, False]])
    y = torch.tensor([0.0, 1.0, 0.0])
    got = losses.td_loss(head_q, mask, y, delta=1.0, fit="action")
    # Q(o,a): 0.5, 1.0, 1.5 -> Huber 0.125, 0, linear beyond delta: 1.5 - 0.5
    torch.testing.assert_close(got, torch.tensor([0.125, 0.0, 1.0]))


def test_vas_term_exactly_zero_with_zero_gradient_where_f_nan():
    head_q = torch.tensor([[0.2, 0.4, 0.0], [0.1, 0.3, 0.5]], requires_grad=True)
    mask = torch.tensor([[True, True, False], [True, True, True]])
    f = torch.tensor([float("nan"), 1.0])
    per_head, _ = losses.vas_loss(head_q, mask, f, fit="heads")
    want = 0.5 * ((1 - 0.1) ** 2 + (1 - 0.3) ** 2 + (1 - 0.5) ** 2) / 3
    assert math.isclose(per_head[1].item(), want, rel_tol=1e-6)
    term, known = losses.vas_loss(head_q, mask, f)  # default: on Q(o, a), the mean of heads
    assert term[0].item() == 0.0 and known.tolist() == [False, True]
    assert math.isclose(term[1].item(), 0.5 * (1 - 0.3) ** 2, rel_tol=1e-6)
    term.sum().backward()
    assert torch.equal(head_q.grad[0], torch.zeros(3))  # exact zeros, no NaN
    assert bool((head_q.grad[1] < 0).all())  # pulls every used head up toward f = 1


def test_vis_loss_on_every_used_head():
    head_q = torch.tensor([[0.0, 5.0, 5.0], [1.0, 0.0, 2.0]])
    mask = torch.tensor([[True, False, False], [True, True, True]])
    got = losses.vis_loss(head_q, mask, torch.tensor([1.0, 1.0]), fit="heads")
    torch.testing.assert_close(got, torch.tensor([1.0, (0 + 1 + 1) / 3]))


def test_vis_loss_on_the_action_value():
    head_q = torch.tensor([[0.0, 5.0, 5.0], [1.0, 0.0, 2.0]])
    mask = torch.tensor([[True, False, False], [True, True, True]])
    got = losses.vis_loss(head_q, mask, torch.tensor([1.0, 0.5]))
    torch.testing.assert_close(got, torch.tensor([1.0, 0.25]))  # Q = 0 and Q = 1


def test_adaptive_weights_fade_where_critic_and_target_disagree():
    f = torch.tensor([0.5, 0.9, 0.1, float("nan")])
    y = torch.tensor([0.5, 0.4, 0.1, 0.3])
    constant = losses.vas_weights(f, y, 2.0, "constant", 0.25)
    torch.testing.assert_close(constant, torch.full((4,), 2.0))
    adaptive = losses.vas_weights(f, y, 2.0, "adaptive", 0.25)
    assert adaptive[0].item() == 2.0 and adaptive[2].item() == 2.0  # agreement: full weight
    assert math.isclose(adaptive[1].item(), 2.0 * math.exp(-2.0), rel_tol=1e-6)
    assert bool(torch.isfinite(adaptive).all())


def test_validity_loss_pushes_admissible_up_and_others_down():
    heads = Heads(*(torch.zeros(2, n, requires_grad=True) for n in (5, 9, 9)))
    adm_row = torch.tensor([0, 0, 1])
    adm = torch.tensor([[1, 2, 3], [0, 4, 0], [2, 0, 0]])  # put 2 on 3, walk to 4, stand up
    loss = losses.validity_loss(heads, torch.tensor([0, 1]), adm_row, adm, ARITY_T, 2)
    loss.backward()
    g_t, g_0, g_1 = (h.grad for h in heads[:3])
    assert g_t[0, 1] < 0 and g_t[0, 0] < 0 and g_t[0, 2] > 0 and g_t[1, 2] < 0
    assert g_0[0, 2] < 0 and g_0[0, 4] < 0 and g_0[0, 3] > 0  # arg0 slots of row 0
    assert g_1[0, 3] < 0 and g_1[0, 4] > 0  # walk-to's object is not an arg1
    assert torch.all(g_0[:, 0] == 0) and torch.all(g_1[:, 0] == 0)  # "no object" left out
    assert torch.all(g_1[1] >= 0)  # row 1 only has an arity-0 action
