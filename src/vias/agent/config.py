"""AgentConfig: the one source of the agent's defaults, validated on construction."""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from vias.agent.runtime import DEVICE_CHOICES, check_device

REPLAY_KINDS = ("prioritized", "uniform", "reward_split")
POLICIES = ("softmax", "epsilon_greedy", "greedy")
BETA_SCHEDULES = ("constant", "adaptive")
CRITIC_FITS = ("action", "heads")
VAS_ACTIONS = ("taken", "admissible")
TRUST_KINDS = ("evidence", "consistency", "constant", "consistency-init", "agreement")
CRITIC_DECAYS = ("constant", "visits", "schedule")
HEAD_KINDS = ("conditioned", "independent")


def _help(text: str, default: Any, training_only: bool = False) -> Any:
    """A field with its default and the one line of help that ``vias train --help`` shows.

    ``training_only``: read only after VIS (by the TD updates, acting, replay), so two runs
    that differ in it share one VIS pre-training (``vias.train.vis_share``)."""
    return field(default=default, metadata={"help": text, "training_only": training_only})


def _training(text: str, default: Any) -> Any:
    """A field that only training reads (see ``_help``)."""
    return _help(text, default, training_only=True)


def training_only_fields() -> tuple[str, ...]:
    """The AgentConfig fields that VIS pre-training does not read."""
    return tuple(f.name for f in fields(AgentConfig) if f.metadata.get("training_only"))


@dataclass
class AgentConfig:
    # --- TD learning ---
    gamma: float = _help("discount factor, in [0, 1]", 0.9)
    lr: float = _help("Adam learning rate (alpha of Eq. 4), > 0", 1e-3)
    # 32, not 64: TD's progress follows the number of updates, not the samples each sees, and
    # an update of 32 costs 0.8 of one of 64 (docs/design/run-time.md, "Fewer or cheaper TD
    # updates")
    batch_size: int = _training("transitions per update, >= 1", 32)
    update_every: int = _training("environment steps per learner update, >= 1", 4)
    learning_starts: int = _training("environment steps before the first update, >= 0", 500)
    target_sync_every: int = _training("C: learner updates between target-network copies, >= 1",
                                       500)
    lr_warmup_updates: int = _training(
        "TD updates over which the learning rate rises linearly from lr / N to lr, >= 0 "
        "(0: none); Adam's first steps move every weight by about lr",
        250,
    )
    policy_averaging: float = _training(
        "tau of the Polyak average of the online weights that the greedy policy uses "
        "(evaluation, serving): after each TD update it moves tau of the way to the online "
        "weights, in [0, 1] (0: the online network itself)",
        0.01,
    )
    grad_clip_norm: float = _help("max global L2 norm of the gradient, > 0 (inf: no clipping)", 5.0)
    huber_delta: float = _training("Huber loss: quadratic below this |TD|, linear above, > 0", 1.0)
    td_fit: str = _training(
        "TD target y fitted by \"action\" Q(o,a), as VIS and VAS fit f, or by each used "
        "head (\"heads\", TDQN's form)",
        "action",
    )
    n_step: int = _training(
        "N of the multi-step TD target y = r_t + ... + gamma^(N-1) r_(t+N-1) + gamma^N max "
        "Q_target(o_(t+N), a'), cut short where the episode ends, >= 1 (1: the paper's "
        "one-step target)",
        1,
    )
    double_q: bool = _training(
        "Double DQN target: the online network picks a', the target values it",
        False,
    )
    # --- VIS / VAS (Eq. 3; Eq. 4 as a loss) and TDQN's validity loss ---
    vas_lambda: float = _training(
        "lambda = beta / alpha of Eq. 4, weight of the (f - Q)^2 term, >= 0",
        0.1,
    )
    beta_schedule: str = _training(
        "\"constant\" lambda, or \"adaptive\" (see losses.vas_weights)",
        "constant",
    )
    adaptive_tolerance: float = _training(
        "adaptive schedule: |f - y| at which the weight is 1/e, > 0",
        0.25,
    )
    critic_fit: str = _help(
        "VIS/VAS fit f to \"action\" Q(o,a) (head mean) or to each of \"heads\"",
        "action",
    )
    vas_actions: str = _training(
        "VAS on every \"admissible\" action the query answered (a query scores them "
        "all), or on the \"taken\" action's f only (the paper's form)",
        "admissible",
    )
    init_weight: float = _training(
        "weight of Eq. 3 on D_init during training, >= 0 (0: the paper)",
        4.0,
    )
    init_batch: int = _training("D_init observations (all their actions) per update, >= 1", 16)
    critic_trust: str = _training(
        "\"evidence\": each of the critic's terms weighed by the evidence against it, "
        "measured on VIS's collection: VAS's lambda x the critic's agreement weight "
        "(agreement_tolerance: 1 unless its ranking goes against the returns the agent "
        "observes), Eq. 3's init_weight on D_init x exp(-(e / trust_tolerance)^2), e its "
        "own Bellman residual (answers that are not returns fade), 0 for a critic that "
        "ranks no action above another in any state of D_init; \"consistency\": both "
        "terms x that residual's factor; \"consistency-init\": only init_weight fades so, "
        "VAS's lambda stays whole; \"agreement\": both terms x the agreement weight, "
        "measured on VIS's collection and again at every evaluation; \"constant\": as "
        "given. Without VIS (TDQN+VAS) nothing is measured and the terms stay whole",
        "evidence",
    )
    agreement_tolerance: float = _help(
        "agreement: the critic's weight is 1 while the rank correlation of its answers with "
        "the observed returns is >= 0 (a ranking that helps or is neutral), and falls "
        "linearly to 0 as it falls to -agreement_tolerance (a ranking that goes against "
        "the returns), > 0",
        0.2,
    )
    trust_tolerance: float = _help(
        "residual at which the critic's terms (and, with vis_trust, VIS's targets) fall to "
        "1/e, > 0", 0.1)
    critic_decay: str = _training(
        "how the critic's terms in training fade with the agent's own evidence: "
        "\"constant\", \"visits\" (each (o, a) pair x n0 / (n0 + n(o, a)), n the agent's "
        "own tries of a in o) or \"schedule\" (x 0.5 ^ (step / critic_half_life))",
        "constant",
    )
    prior_visits: float = _training("visits: n0, the tries of (o, a) the critic counts as, > 0",
                                    8.0)
    critic_half_life: int = _training("schedule: environment steps over which the critic's "
                                      "terms halve, >= 1", 5000)
    fresh_optimizer: bool = _training(
        "training starts with a fresh Adam after VIS (the paper: no)",
        True,
    )
    validity_loss_weight: float = _training("TDQN's BCE on admissible templates/objects, >= 0", 0.0)
    # --- action selection ---
    policy: str = _training("\"softmax\" (paper), \"epsilon_greedy\" or \"greedy\"", "softmax")
    temperature: float = _training("softmax temperature, >= 0 (0: greedy); Q lies in 0..1", 0.1)
    greedy_episode_every: int = _training(
        "every N-th training episode is acted by the evaluation's greedy policy (the "
        "averaged weights), so that TD sees the states that policy reaches, its loops "
        "included, >= 0 (0: none; the paper acts by the policy above only)",
        0,
    )
    epsilon_start: float = _training("epsilon-greedy: epsilon at step 0, in [0, 1]", 1.0)
    epsilon_end: float = _training("epsilon-greedy: final epsilon, in [0, 1]", 0.05)
    epsilon_decay_steps: int = _training("epsilon-greedy: steps of linear decay, >= 1", 10_000)
    # --- network ---
    heads: str = _help(
        "argument heads see the template, or TDQN's \"independent\" ones",
        "conditioned",
    )
    goal_encoder: bool = _help(
        "a second GRU over the goal sentence (needs the \"obs\" marker)",
        True,
    )
    mentions: bool = _help(
        "argument heads see where the object is named (goal, room, ...); conditioned "
        "heads only",
        True,
    )
    embedding_dim: int = _help("word embedding size, >= 1", 64)
    hidden_size: int = _help("GRU and MLP width, >= 1", 128)
    max_tokens: int = _help("observation tokens kept (the rest is cut), >= 1", 128)
    drop_fillers: bool = _help("leave articles and fixed phrases out of the agent's tokens", False)
    # --- replay ---
    replay: str = _training(
        "\"prioritized\" (paper), \"uniform\" or \"reward_split\" (TDQN)",
        "prioritized",
    )
    buffer_size: int = _training("transitions kept, >= 1", 50_000)
    per_alpha: float = _training("PER: priority exponent, in [0, 1]", 0.6)
    per_beta_start: float = _training("PER: initial importance-weight exponent, in [0, 1]", 0.4)
    per_beta_steps: int = _training("PER: updates over which beta rises linearly to 1, >= 1",
                                    20_000)
    per_eps: float = _training("PER: added to |TD| so no priority is 0, > 0", 1e-6)
    positive_fraction: float = _training(
        "reward_split: share of a batch from r > 0 transitions, [0, 1]",
        0.5,
    )
    # --- runtime ---
    num_threads: int = _help("torch CPU threads set by the learner, >= 0 (0: leave torch's)", 1)
    device: str = _help(
        "where the networks run: cpu, cuda (cuda:N), or auto (a GPU when torch sees one)",
        "cpu",
    )
    target_cache_size: int = _training(
        "distinct o' whose target heads are reused until a sync, >= 0",
        4096,
    )

    def __post_init__(self):
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field outside its range."""
        c = self
        _in(c, "gamma", 0.0, 1.0)
        _pos(c, "lr")
        _int_min(c, "batch_size", 1)
        _int_min(c, "update_every", 1)
        _int_min(c, "learning_starts", 0)
        _int_min(c, "target_sync_every", 1)
        _int_min(c, "lr_warmup_updates", 0)
        _int_min(c, "n_step", 1)
        _in(c, "policy_averaging", 0.0, 1.0)
        _pos(c, "grad_clip_norm", allow_inf=True)
        _pos(c, "huber_delta")
        _min(c, "vas_lambda", 0.0)
        _min(c, "validity_loss_weight", 0.0)
        _choice(c, "beta_schedule", BETA_SCHEDULES)
        _pos(c, "adaptive_tolerance")
        _choice(c, "critic_fit", CRITIC_FITS)
        _choice(c, "vas_actions", VAS_ACTIONS)
        _min(c, "init_weight", 0.0)
        _choice(c, "critic_trust", TRUST_KINDS)
        _pos(c, "trust_tolerance")
        _pos(c, "agreement_tolerance")
        _choice(c, "critic_decay", CRITIC_DECAYS)
        _pos(c, "prior_visits")
        _int_min(c, "critic_half_life", 1)
        _int_min(c, "init_batch", 1)
        _choice(c, "td_fit", CRITIC_FITS)
        _choice(c, "heads", HEAD_KINDS)
        if c.validity_loss_weight > 0 and c.heads != "independent":
            _fail("validity_loss_weight", c.validity_loss_weight,
                  "0 unless heads = 'independent' (TDQN's validity loss scores objects "
                  "without a template)")
        _choice(c, "policy", POLICIES)
        _min(c, "temperature", 0.0)
        _int_min(c, "greedy_episode_every", 0)
        _in(c, "epsilon_start", 0.0, 1.0)
        _in(c, "epsilon_end", 0.0, 1.0)
        _int_min(c, "epsilon_decay_steps", 1)
        _int_min(c, "embedding_dim", 1)
        _int_min(c, "hidden_size", 1)
        _int_min(c, "max_tokens", 1)
        _choice(c, "replay", REPLAY_KINDS)
        _int_min(c, "buffer_size", 1)
        _in(c, "per_alpha", 0.0, 1.0)
        _in(c, "per_beta_start", 0.0, 1.0)
        _int_min(c, "per_beta_steps", 1)
        _pos(c, "per_eps")
        _in(c, "positive_fraction", 0.0, 1.0)
        _int_min(c, "num_threads", 0)
        _int_min(c, "target_cache_size", 0)
        try:
            check_device(c.device)
        except ValueError:
            _fail("device", c.device, DEVICE_CHOICES)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> AgentConfig:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"AgentConfig: unknown field(s) {unknown}; known: {sorted(known)}")
        return cls(**d)


def _fail(name: str, value: Any, allowed: str) -> None:
    raise ValueError(f"AgentConfig.{name} = {value!r} is invalid: must be {allowed}")


def _number(c: AgentConfig, name: str) -> float:
    v = getattr(c, name)
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or math.isnan(v):
        _fail(name, v, "a number")
    return v


def _in(c: AgentConfig, name: str, lo: float, hi: float) -> None:
    v = _number(c, name)
    if not lo <= v <= hi:
        _fail(name, v, f"in [{lo:g}, {hi:g}]")


def _min(c: AgentConfig, name: str, lo: float) -> None:
    v = _number(c, name)
    if not (lo <= v < math.inf):
        _fail(name, v, f">= {lo:g} and finite")


def _pos(c: AgentConfig, name: str, allow_inf: bool = False) -> None:
    v = _number(c, name)
    if not (v > 0 and (allow_inf or v < math.inf)):
        _fail(name, v, "> 0" + ("" if allow_inf else " and finite"))


def _int_min(c: AgentConfig, name: str, lo: int) -> None:
    v = getattr(c, name)
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < lo:
        _fail(name, v, f"an integer >= {lo}")


def _choice(c: AgentConfig, name: str, allowed: tuple[str, ...]) -> None:
    v = getattr(c, name)
    if v not in allowed:
        _fail(name, v, "one of " + ", ".join(repr(a) for a in allowed))
