"""TDQNLearner: online and target networks, Adam, and the TDQN + VIAS updates.

    update(batch[, init]):
                     Huber TD per head (Eq. 5 target, max over admissible a' only)
                     + vas_lambda * (f - Q)^2 / 2 where f is known (Eq. 4 as a loss), on the
                       taken action or on every admissible action the query answered
                     + validity_loss_weight * TDQN's validity BCE (optional),
                     importance-weighted;
                     + init_weight * (f - Q)^2 on a sample of D_init (Eq. 3 kept in the loss);
                     gradient-norm clipping; target copy every C updates.
    pretrain_step:   VIS, Eq. 3: (f - Q(o, a))^2 over a sample of D_init.

See ``vias.agent.losses`` for the exact terms.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from vias.agent import losses
from vias.agent.config import AgentConfig
from vias.agent.mentions import MentionIndex
from vias.agent.network import Heads, TDQNNetwork, arity_tensor, head_values
from vias.agent.policy import score_actions
from vias.agent.replay.base import Batch
from vias.agent.replay.init_buffer import InitBatch
from vias.agent.runtime import resolve_device, torch_setup


@dataclass(frozen=True)
class CriticPairWeights:
    """The critic's weight on each pair of an update: every admissible action of each replayed
    o [K] (batch order of ``adm_actions``), each taken action [B], each D_init pair [M]."""

    admissible: torch.Tensor
    taken: torch.Tensor
    init: torch.Tensor | None = None


class TDQNLearner:
    def __init__(
        self,
        config: AgentConfig,
        vocab_size: int,
        n_templates: int,
        n_objects: int,
        template_arity: Sequence[int],
        seed: int = 0,
        goal_token: int | None = None,
        mentions: MentionIndex | None = None,
    ):
        if len(template_arity) != n_templates:
            raise ValueError(
                f"template_arity has {len(template_arity)} entries, n_templates={n_templates}"
            )
        self.config = config
        if config.num_threads:
            torch_setup(config.num_threads)
        self.device = resolve_device(config.device)
        self.arity = arity_tensor(template_arity).to(self.device)
        with torch.random.fork_rng(devices=[]):  # reproducible init, global RNG untouched
            torch.manual_seed(seed)
            self.online = TDQNNetwork(
                vocab_size,
                n_templates,
                n_objects,
                config.embedding_dim,
                config.hidden_size,
                heads=config.heads,
                goal_token=goal_token if config.goal_encoder else None,
                mentions=mentions if config.mentions and config.heads == "conditioned" else None,
                # on a GPU, nn.GRU's cuDNN kernels; on a CPU, the packed GRU for training
                recurrence="native" if self.device.type == "cuda" else "packed",
            ).to(self.device)
        self.target = copy.deepcopy(self.online).requires_grad_(False)
        # Polyak average of the online weights: the greedy policy (policy_averaging > 0)
        self._averaged = (copy.deepcopy(self.online).requires_grad_(False)
                          if config.policy_averaging > 0 else None)
        self._averaged_behind = False  # VIS moved the online weights since the last copy
        self.optimizer = _adam(self.online.parameters(), config.lr)
        self.n_updates = 0
        self.n_pretrain_steps = 0
        # Polyak average of the online weights over VIS's updates (pretrain_step's
        # ``averaging``), until finish_pretraining() puts it in place
        self.iterate_average: TDQNNetwork | None = None
        self._averaged_steps = 0
        # target-network heads of distinct o' (key: token bytes), valid until the next sync
        self._target_cache: dict[bytes, torch.Tensor] = {}

    # ------------------------------------------------------------------ acting
    def q_values(
        self, obs_tokens: Sequence[np.ndarray], admissible: Sequence[np.ndarray]
    ) -> list[np.ndarray]:
        """Q(o, a) of the admissible actions of each state (online network)."""
        return score_actions(self.online, obs_tokens, admissible, self.arity)

    def policy_q_values(
        self, obs_tokens: Sequence[np.ndarray], admissible: Sequence[np.ndarray]
    ) -> list[np.ndarray]:
        """Q(o, a) that the greedy policy acts on (evaluation, serving): the Polyak-averaged
        weights with ``policy_averaging`` > 0, else the online network's."""
        network = self.online if self.averaged is None else self.averaged
        return score_actions(network, obs_tokens, admissible, self.arity)

    # ---------------------------------------------------------------- learning
    def update(self, batch: Batch, init: InitBatch | None = None,
               trust: float = 1.0, pairs: CriticPairWeights | None = None,
               vas_trust: float | None = None) -> dict[str, Any]:
        """One gradient step on a replay batch (and, with ``init``, on a sample of D_init).
        ``trust`` scales the critic's terms, init_weight and vas_lambda (``vas_trust``, where
        given, scales vas_lambda instead); ``pairs`` weighs them per (o, a) pair
        (``vias.methods.evidence``).

        Returns floats, all from before the step: ``loss`` (the minimised total), ``td_loss``
        (mean per-head Huber term), ``vas_loss`` (mean (f - Q)^2 / 2 over the transitions with
        a known f, before lambda), ``vas_fraction`` (share of those), ``init_loss`` (mean
        (f - Q)^2 over the D_init pairs, before init_weight), ``validity_loss``, ``mean_q``
        (mean Q(o, a)), ``mean_abs_td``, ``grad_norm`` (before clipping); and ``td_errors``,
        a numpy array [B] of |y - Q(o, a)| of the full action, for
        ``buffer.update_priorities(batch.indices, stats.pop("td_errors"))``.
        """
        cfg = self.config
        batch = batch.to(self.device)
        init = None if init is None else init.to(self.device)
        init_weight = trust * cfg.init_weight
        with_init = init is not None and init_weight > 0
        if with_init:  # one encoder pass over the replay's and D_init's observations
            tokens, lengths = _stack_padded((batch.obs_tokens, init.obs_tokens),
                                            (batch.obs_lengths, init.obs_lengths))
            heads = self.online(tokens, lengths)
        else:
            heads = self.online(batch.obs_tokens, batch.obs_lengths)
        head_q, mask = head_values(heads, batch.obs_index, batch.actions, self.arity)
        q = head_q.sum(1) / mask.sum(1)  # Q(o,a) = (Q_u + Q_x + Q_y) / k
        with torch.no_grad():
            next_heads = self._target_heads(batch)
            selector = (self.online(batch.next_tokens, batch.next_lengths)
                        if cfg.double_q else None)
            y = losses.td_targets(
                next_heads,
                batch.next_index[batch.next_row],
                batch.next_row,
                batch.next_actions,
                self.arity,
                batch.rewards,
                batch.terminated,
                cfg.gamma,
                selector,
                batch.bootstrap_steps if cfg.n_step > 1 else None,
            )
        td = losses.td_loss(head_q, mask, y, cfg.huber_delta, cfg.td_fit)
        if cfg.vas_actions == "admissible":
            vas, known = self._vas_admissible(heads, batch, pairs)
        else:
            vas, known = losses.vas_loss(head_q, mask, batch.f, cfg.critic_fit,
                                         None if pairs is None else pairs.taken.to(self.device))
        vas_lambda = (trust if vas_trust is None else vas_trust) * cfg.vas_lambda
        weights = losses.vas_weights(batch.f, y, vas_lambda, cfg.beta_schedule,
                                     cfg.adaptive_tolerance)
        per_sample = td + weights * vas  # Eq. 4 as a loss
        loss = (batch.weights * per_sample).mean()
        zero = torch.zeros((), device=self.device)
        init_loss = zero
        if with_init:  # Eq. 3 on D_init, kept during training
            init_loss = self._init_loss(
                init, heads, offset=len(batch.obs_tokens),
                pair_weight=None if pairs is None or pairs.init is None
                else pairs.init.to(self.device))
            loss = loss + init_weight * init_loss
        validity = zero
        if cfg.validity_loss_weight > 0 and len(batch.adm_row):
            validity = losses.validity_loss(
                heads, batch.obs_index, batch.adm_row, batch.adm_actions, self.arity, len(batch)
            )
            loss = loss + cfg.validity_loss_weight * validity
        grad_norm = self._step(loss, self._td_learning_rate())
        if self.averaged is not None:
            _move_towards(self.averaged, self.online, cfg.policy_averaging)
        self.n_updates += 1
        if self.n_updates % cfg.target_sync_every == 0:
            self.sync_target()
        with torch.no_grad():
            abs_td = (y - q).abs()
            n_known = known.sum()
            stats = torch.stack(
                [
                    loss,
                    td.mean(),
                    vas.sum() / n_known.clamp(min=1),
                    validity,
                    init_loss,
                    q.mean(),
                    abs_td.mean(),
                    grad_norm,
                    n_known / len(batch),
                ]
            ).tolist()
        names = (
            "loss",
            "td_loss",
            "vas_loss",
            "validity_loss",
            "init_loss",
            "mean_q",
            "mean_abs_td",
            "grad_norm",
            "vas_fraction",
        )
        out: dict[str, Any] = dict(zip(names, stats, strict=True))
        out["td_errors"] = abs_td.cpu().numpy()
        return out

    def _vas_admissible(self, heads: Heads, batch: Batch, pairs: CriticPairWeights | None
                        ) -> tuple[torch.Tensor, torch.Tensor]:
        """The VAS term over the admissible actions the query answered (Eq. 4 as a loss),
        with Q(o, a') computed for those pairs alone: an unanswered pair's term is exactly
        0 in value and gradient, so leaving it out changes no bit, and most pairs are
        unanswered (a critic is asked every few steps; never without one)."""
        asked = torch.nonzero(~torch.isnan(batch.adm_f)).squeeze(1)
        if len(asked) == 0:
            zeros = torch.zeros(len(batch), device=self.device)
            return zeros, zeros.bool()
        rows = batch.adm_row[asked]
        adm_q, adm_mask = head_values(heads, batch.obs_index[rows], batch.adm_actions[asked],
                                      self.arity)
        return losses.vas_loss_admissible(
            adm_q, adm_mask, batch.adm_f[asked], rows, len(batch), self.config.critic_fit,
            None if pairs is None else pairs.admissible.to(self.device)[asked],
        )

    def pretrain_step(self, init: InitBatch, averaging: float = 0.0) -> dict[str, float]:
        """One VIS step (Eq. 3) on a sample of D_init: minimise (f - Q(o, a))^2.

        With ``averaging`` (tau > 0), ``iterate_average`` moves max(tau, 1 / n) of the way
        to the weights of the n-th averaged step: the plain mean of the first 1 / tau steps,
        then a Polyak average, so a short pre-training is not averaged with the first
        step's weights. Call ``finish_pretraining()`` (or ``sync_target()``) after it."""
        loss = self._init_loss(init.to(self.device))
        grad_norm = self._step(loss)
        if averaging > 0:
            if self.iterate_average is None:
                self.iterate_average = copy.deepcopy(self.online).requires_grad_(False)
                self._averaged_steps = 1
            else:
                self._averaged_steps += 1
                _move_towards(self.iterate_average, self.online,
                              max(averaging, 1.0 / self._averaged_steps))
        # training starts from the pre-trained weights: the policy's average is set to them
        # when it is next read, not copied after every VIS update
        self._averaged_behind = self._averaged is not None
        self.n_pretrain_steps += 1
        return {"vis_loss": float(loss.detach()), "grad_norm": float(grad_norm)}

    @torch.no_grad()
    def finish_pretraining(self) -> None:
        """The end of VIS: the online weights become the iterate average where one was kept
        (the policy's average and the target network follow them)."""
        if self.iterate_average is not None:
            self.online.load_state_dict(self.iterate_average.state_dict())
            self.iterate_average = None
            self._averaged_behind = self._averaged is not None
        self.sync_target()

    @torch.no_grad()
    def shrink_values(self, prior: float, trust: float) -> None:
        """Every head value h becomes prior + trust (h - prior), so Q(o, a), a mean of heads,
        does too: the output layers' weights x trust, their biases moved towards the prior.
        The ranking of actions in every state is kept exactly. Syncs the target network."""
        if not 0.0 <= trust <= 1.0:
            raise ValueError(f"shrink_values: trust must be in [0, 1], got {trust!r}")
        net = self.online
        for layer in (net.template_head, net.arg0_head, net.arg1_head):
            layer.weight.mul_(trust)
            layer.bias.mul_(trust).add_((1.0 - trust) * prior)
        if self.averaged is not None:
            self.averaged.load_state_dict(self.online.state_dict())
        self.sync_target()

    @torch.no_grad()
    def init_loss(self, init: InitBatch) -> float:
        """Eq. 3 on ``init`` without a step (VIS's held-out loss)."""
        return float(self._init_loss(init.to(self.device)))

    def _init_loss(self, init: InitBatch, heads: Heads | None = None,
                   offset: int = 0, pair_weight: torch.Tensor | None = None) -> torch.Tensor:
        """Eq. 3: mean over the pairs of (f - Q(o, a))^2 (of each used head with
        ``critic_fit="heads"``), each times its ``pair_weight`` when given. ``heads``: the
        online heads of rows that hold ``init``'s observations from row ``offset`` on
        (computed here when not given)."""
        if bool(torch.isnan(init.f).any()):
            raise ValueError("D_init has NaN values (keep only the answered pairs)")
        if heads is None:
            heads = self.online(init.obs_tokens, init.obs_lengths)
        head_q, mask = head_values(heads, init.obs_index + offset, init.actions, self.arity)
        return losses.vis_loss(head_q, mask, init.f, self.config.critic_fit,  # Eq. 3
                               pair_weight).mean()

    def reset_optimizer(self) -> None:
        """A fresh Adam (moments and step count at zero), the parameters kept."""
        self.optimizer = _adam(self.online.parameters(), self.config.lr)

    def forget_sequences(self) -> None:
        """Every network drops the states kept for its next single sequence, so what comes
        next is computed as after a resume from here (``Trainer`` calls it at checkpoints)."""
        for net in (self.online, self.target, self.averaged, self.iterate_average):
            if net is not None:
                net.forget_sequences()

    def sync_target(self) -> None:
        """Copy the online network into the target network."""
        self.target.load_state_dict(self.online.state_dict())
        self._target_cache.clear()

    @property
    def averaged(self) -> TDQNNetwork | None:
        """The Polyak average of the online weights (None without ``policy_averaging``),
        first set to the online weights where VIS moved them since it was last read."""
        if self._averaged_behind:
            self._averaged.load_state_dict(self.online.state_dict())
            self._averaged_behind = False
        return self._averaged

    def _td_learning_rate(self) -> float:
        """lr, rising linearly over the first ``lr_warmup_updates`` TD updates."""
        warmup = self.config.lr_warmup_updates
        if warmup <= 0:
            return self.config.lr
        return self.config.lr * min(1.0, (self.n_updates + 1) / warmup)

    def _step(self, loss: torch.Tensor, lr: float | None = None) -> torch.Tensor:
        for group in self.optimizer.param_groups:
            group["lr"] = self.config.lr if lr is None else lr
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(
            self.online.parameters(), self.config.grad_clip_norm
        )
        self.optimizer.step()
        return grad_norm.detach()

    def _target_heads(self, batch: Batch) -> Heads:
        """Target-network heads of the batch's distinct o' (cached by token bytes if enabled)."""
        size = self.config.target_cache_size
        if size <= 0:
            return self.target(batch.next_tokens, batch.next_lengths)
        cache = self._target_cache
        missing = [j for j, key in enumerate(batch.next_keys) if key not in cache]
        if missing:
            if len(cache) + len(missing) > size:
                cache.clear()
                missing = list(range(len(batch.next_keys)))
            rows = torch.tensor(missing, device=batch.next_lengths.device)
            lengths = batch.next_lengths[rows]
            fresh = self.target(batch.next_tokens[rows, : int(lengths.max())], lengths)
            flat = torch.cat(fresh[:3], 1)
            for j, row in zip(missing, flat, strict=True):
                cache[batch.next_keys[j]] = row
        rows = torch.stack([cache[key] for key in batch.next_keys])
        return self.target.heads_from_rows(
            rows, self.target.mention_codes(batch.next_tokens, batch.next_lengths))

    # ------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        cache_keys = list(self._target_cache)
        return {
            "config": self.config.to_dict(),
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "averaged": None if self.averaged is None else self.averaged.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "n_updates": self.n_updates,
            "n_pretrain_steps": self.n_pretrain_steps,
            "target_cache_keys": cache_keys,
            "target_cache": (
                torch.stack([self._target_cache[k] for k in cache_keys]) if cache_keys else None
            ),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.forget_sequences()
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        if self.averaged is not None:  # a state without one: VIS shared by a run without it
            self.averaged.load_state_dict(state.get("averaged") or state["online"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.n_updates = int(state["n_updates"])
        self.n_pretrain_steps = int(state["n_pretrain_steps"])
        keys, rows = state.get("target_cache_keys") or [], state.get("target_cache")
        self._target_cache = (dict(zip(keys, rows.to(self.device).clone(), strict=True))
                              if keys else {})


def _stack_padded(tokens: Sequence[torch.Tensor], lengths: Sequence[torch.Tensor]
                  ) -> tuple[torch.Tensor, torch.Tensor]:
    """Padded token batches [U_i, T_i] stacked into one [sum U_i, max T_i] batch."""
    width = max(t.shape[1] for t in tokens)
    return (torch.cat([torch.nn.functional.pad(t, (0, width - t.shape[1])) for t in tokens]),
            torch.cat(list(lengths)))


def _adam(params, lr: float) -> torch.optim.Adam:
    """Adam, fused into one kernel where this torch has it for CPU (about 2.5x faster here)."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=lr, fused=True)
    except (RuntimeError, TypeError):
        return torch.optim.Adam(params, lr=lr)


@torch.no_grad()
def _move_towards(average: torch.nn.Module, online: torch.nn.Module, tau: float) -> None:
    """A Polyak step: average <- average + tau (online - average), parameter by parameter."""
    torch._foreach_lerp_(list(average.parameters()), list(online.parameters()), tau)
