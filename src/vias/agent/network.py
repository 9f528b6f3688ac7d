"""Template-DQN network (paper Sec. 3.2): GRU encoders of the observation text, three Q heads.

    tokens -> embedding -> GRU over the whole text   (state after the last real token)
                        -> GRU over the goal sentence (the tokens before "Obs:")
           -> MLP -> Q_template(o, u), Q_arg0(o, x | u), Q_arg1(o, y | u)

The value of a full action a = (u, x, y) is the mean of the heads its template uses:
Q(o, a) = (Q_u + Q_x + Q_y) / k, with k = 1 + arity(u) (arity 0: Q_u alone; 1: Q_u and Q_x).
Object id 0 means "no object" and fills unused slots.

Three choices depart from the original TDQN, each with the original as an option:
- ``heads="conditioned"`` (default): the argument heads see the template, Q_x = w_x .
  relu(A z + e_u) + b_x, so "grab the plate" and "put the plate on ..." get their own object
  values; ``heads="independent"`` is TDQN's Q_x = w_x . z + b_x shared by every template.
  With independent heads one object value must serve walk, grab and put at once, which
  cannot express "the plate is worth grabbing, the cereal is not, yet both are worth
  walking to"; greedy policies then grab and drop the wrong object in a loop.
- ``goal_token`` (the id of "obs"): a second GRU reads the goal sentence alone, so what is
  asked for does not have to survive 60 tokens of room description in the first GRU's
  state. The original TDQN likewise runs four GRUs over four strings.
- ``mentions`` (a ``MentionIndex``): the argument heads also see where the object is named
  in the text (goal, description, held, previous action; see ``vias.agent.mentions``):
  Q_x = w_x . relu(h_o + e_u + M m(o, x)) + b_x.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from vias.agent.gru import PrefixTrie, trie_gru
from vias.agent.mentions import MentionIndex
from vias.agent.prefix_states import LastSequenceStates

# Without gradients, nn.GRU's C++ loop beats the trie's Python loop on small batches
# (acting: one state; evaluation); from this many sequences on, the trie GRU is faster.
NATIVE_BELOW = 32
HEAD_KINDS = ("conditioned", "independent")


class Heads(NamedTuple):
    """Q heads of a batch of observations.

    Independent heads: ``arg0``/``arg1`` are the object values [B, n_objects]. Conditioned
    heads: they are the per-state argument features [B, hidden] and ``scorer`` turns a
    (state, template, object) triple into a value, so no [B, n_templates, n_objects] table
    is ever built.
    """

    template: torch.Tensor  # [B, n_templates]
    arg0: torch.Tensor  # [B, n_objects] or [B, hidden]
    arg1: torch.Tensor  # [B, n_objects] or [B, hidden]
    scorer: ConditionedArgs | None = None
    mentions: torch.Tensor | None = None  # [B, n_objects] uint8 mention codes, when read


class ConditionedArgs:
    """Q_x(o, x | u) = w_x . relu(h_o + e_u [+ M m(o, x)]) + b_x for the argument slots."""

    def __init__(self, net: TDQNNetwork):
        self.net = net

    def values(self, slot: int, heads: Heads, rows: torch.Tensor,
               templates: torch.Tensor, objects: torch.Tensor) -> torch.Tensor:
        net = self.net
        features = (heads.arg0, heads.arg1)[slot]
        context = (net.arg0_template, net.arg1_template)[slot].weight[templates]
        out = (net.arg0_head, net.arg1_head)[slot]
        hidden = features[rows] + context
        if net.mentions is not None:
            named = net.mentions.unpack(heads.mentions[rows, objects])
            hidden = hidden + (net.arg0_mention, net.arg1_mention)[slot](named)
        hidden = F.relu(hidden)
        return (hidden * out.weight[objects]).sum(1) + out.bias[objects]


class TDQNNetwork(nn.Module):
    """Observation text -> Q heads.

    ``recurrence``: "packed" (default) runs the GRU over the batch's prefix trie
    (``vias.agent.gru``: each distinct prefix once) for training and for large no-grad
    batches (target network), ``nn.GRU`` for small no-grad batches (acting);
    "native" always uses ``nn.GRU``. Both compute the same function of the same parameters.
    One sequence without gradients on the CPU (acting) resumes from the prefix it shares
    with the last one read so (``vias.agent.prefix_states``); ``forget_sequences()``
    drops those states.
    """

    def __init__(
        self,
        vocab_size: int,
        n_templates: int,
        n_objects: int,
        embedding_dim: int = 64,
        hidden_size: int = 128,
        recurrence: str = "packed",
        heads: str = "conditioned",
        goal_token: int | None = None,
        mentions: MentionIndex | None = None,
    ):
        super().__init__()
        if recurrence not in ("packed", "native"):
            raise ValueError(f"recurrence must be 'packed' or 'native', got {recurrence!r}")
        if heads not in HEAD_KINDS:
            raise ValueError(f"heads must be one of {HEAD_KINDS}, got {heads!r}")
        self.recurrence = recurrence
        self.conditioned = heads == "conditioned"
        self.goal_token = goal_token
        self.embedding = nn.Embedding(vocab_size, embedding_dim, padding_idx=0)
        self.gru = nn.GRU(embedding_dim, hidden_size, batch_first=True)
        features = hidden_size
        if goal_token is not None:
            self.goal_gru = nn.GRU(embedding_dim, hidden_size, batch_first=True)
            features += hidden_size
        self.hidden = nn.Linear(features, hidden_size)
        self.template_head = nn.Linear(hidden_size, n_templates)
        self.arg0_head = nn.Linear(hidden_size, n_objects)
        self.arg1_head = nn.Linear(hidden_size, n_objects)
        if self.conditioned:
            self.arg0_features = nn.Linear(hidden_size, hidden_size)
            self.arg1_features = nn.Linear(hidden_size, hidden_size)
            self.arg0_template = nn.Embedding(n_templates, hidden_size)
            self.arg1_template = nn.Embedding(n_templates, hidden_size)
            self.scorer = ConditionedArgs(self)
        if mentions is not None and not self.conditioned:
            raise ValueError("mentions need conditioned heads")
        self.mentions = mentions
        self._last_sequences = {"gru": LastSequenceStates(), "goal_gru": LastSequenceStates()}
        if mentions is not None:
            self.arg0_mention = nn.Linear(mentions.n_features, hidden_size, bias=False)
            self.arg1_mention = nn.Linear(mentions.n_features, hidden_size, bias=False)
            for layer in (self.arg0_mention, self.arg1_mention):
                nn.init.zeros_(layer.weight)  # start as the network without them

    @property
    def arg_width(self) -> int:
        """Width of ``Heads.arg0``: objects (independent) or argument features (conditioned)."""
        return self.arg0_features.out_features if self.conditioned else self.arg0_head.out_features

    def encode(self, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Text features: [B, hidden], or [B, 2 hidden] with the goal GRU's state."""
        width = tokens.shape[1]
        lengths = lengths.clamp(1, width)
        state = self._run_gru(self.gru, tokens, lengths)
        if self.goal_token is None:
            return state
        marker = tokens == self.goal_token
        goal_lengths = torch.where(marker.any(1), marker.to(torch.int8).argmax(1), lengths)
        goal_lengths = goal_lengths.clamp(1, width)
        goal_width = int(goal_lengths.max())
        goal = self._run_gru(self.goal_gru, tokens[:, :goal_width], goal_lengths)
        return torch.cat([state, goal], 1)

    def _run_gru(self, gru: nn.GRU, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """``gru``'s state after each sequence's last token: [B, hidden]."""
        needs_grad = torch.is_grad_enabled() and gru.weight_hh_l0.requires_grad
        if not needs_grad and len(tokens) == 1 and tokens.device.type == "cpu":
            name = "gru" if gru is self.gru else "goal_gru"
            return self._last_sequences[name].final_state(gru, self.embedding,
                                                          tokens[0, : int(lengths[0])])
        if self.recurrence == "native" or (not needs_grad and len(tokens) < NATIVE_BELOW):
            out, _ = gru(self.embedding(tokens))
            return out[torch.arange(len(tokens), device=tokens.device), lengths - 1]
        hidden = gru.hidden_size
        trie = PrefixTrie.from_tokens(tokens, lengths).to(tokens.device)
        flat_tokens = tokens.reshape(-1)[trie.token_index]
        b_hh = gru.bias_hh_l0
        # r and z recurrent biases add to the input term (see vias.agent.gru)
        bias = gru.bias_ih_l0 + torch.cat([b_hh[: 2 * hidden], b_hh.new_zeros(hidden)])
        if self.embedding.num_embeddings <= len(flat_tokens):
            # W_ih e + b for every word once, then a lookup per token
            table = F.linear(self.embedding.weight, gru.weight_ih_l0, bias)
            gi = F.embedding(flat_tokens, table)
        else:
            gi = F.linear(self.embedding(flat_tokens), gru.weight_ih_l0, bias)
        return trie_gru(gi, gru.weight_hh_l0, b_hh[2 * hidden :], trie)

    def forget_sequences(self) -> None:
        """Drop the states kept for the next single sequence (``vias.agent.prefix_states``)."""
        for states in self._last_sequences.values():
            states.clear()

    def forward(self, tokens: torch.Tensor, lengths: torch.Tensor) -> Heads:
        z = F.relu(self.hidden(self.encode(tokens, lengths)))
        if self.conditioned:
            return Heads(self.template_head(z), self.arg0_features(z), self.arg1_features(z),
                         self.scorer, self.mention_codes(tokens, lengths))
        return Heads(self.template_head(z), self.arg0_head(z), self.arg1_head(z))

    def mention_codes(self, tokens: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor | None:
        """The mention codes [B, n_objects] of the observations, None without mentions."""
        if self.mentions is None:
            return None
        return self.mentions.codes(tokens, lengths)

    def heads_from_rows(self, rows: torch.Tensor, mentions: torch.Tensor | None = None) -> Heads:
        """Heads from rows of ``torch.cat(heads[:3], 1)`` (the learner's target cache), with
        the observations' mention codes (``mention_codes``) when the argument heads read them."""
        n_t, width = self.template_head.out_features, self.arg_width
        template, arg0, arg1 = rows.split([n_t, width, width], 1)
        if self.mentions is not None and mentions is None:
            raise ValueError("heads_from_rows: this network reads mention codes; pass them")
        return Heads(template, arg0, arg1, self.scorer if self.conditioned else None,
                     mentions if self.mentions is not None else None)


def arity_tensor(template_arity: Sequence[int] | np.ndarray | torch.Tensor) -> torch.Tensor:
    """Template arities as a LongTensor, each checked to be 0, 1 or 2."""
    arity = torch.as_tensor(np.asarray(template_arity), dtype=torch.long)
    if arity.ndim != 1 or bool(((arity < 0) | (arity > 2)).any()):
        raise ValueError(f"template_arity must be a list of 0, 1 or 2, got {template_arity}")
    return arity


def head_values(
    heads: Heads, state_index: torch.Tensor, actions: torch.Tensor, arity: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-head values of actions and which heads each action uses.

    state_index: [M] row of ``heads`` each action belongs to; actions: [M, 3] (u, x, y) ids;
    arity: [n_templates] LongTensor. Returns values [M, 3] (Q_u, Q_x, Q_y; 0 where unused) and
    a bool mask [M, 3] of the heads used.
    """
    u, x, y = actions[:, 0], actions[:, 1], actions[:, 2]
    k = arity[u]
    mask = torch.stack([torch.ones_like(k, dtype=torch.bool), k >= 1, k >= 2], 1)
    if heads.scorer is None:
        q_x, q_y = heads.arg0[state_index, x], heads.arg1[state_index, y]
    else:
        q_x = heads.scorer.values(0, heads, state_index, u, x)
        q_y = heads.scorer.values(1, heads, state_index, u, y)
    values = torch.stack([heads.template[state_index, u], q_x, q_y], 1)
    # where, not multiply: an unused head's value may be anything (inf included)
    return torch.where(mask, values, torch.zeros((), dtype=values.dtype)), mask


def action_values(
    heads: Heads,
    state_index: torch.Tensor,
    actions: torch.Tensor,
    template_arity: Sequence[int] | np.ndarray | torch.Tensor,
) -> torch.Tensor:
    """Q(o, a) = mean of the heads the template uses, for a flat list of actions: [M].

    state_index: [M] batch row of each action; actions: [M, 3] (template, arg0, arg1) ids.
    """
    arity = (
        template_arity if isinstance(template_arity, torch.Tensor) else arity_tensor(template_arity)
    )
    values, mask = head_values(heads, state_index, actions, arity)
    return values.sum(1) / mask.sum(1)  # Q(o,a) = (Q_u + Q_x + Q_y) / k
