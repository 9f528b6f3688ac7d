"""The configuration of one run: typed dataclasses, the single source of defaults.

``RunConfig`` holds what is run (task, method, critic, seed, budget), ``ShapingConfig``
how the critic shapes learning, and ``AgentConfig`` (``vias.agent``) the TDQN agent.
The CLI derives its flags from these fields (``vias.cli.options``), so a default lives here
and only here.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vias.agent.config import AgentConfig
from vias.games import GAME_TASK_FORMS, check_task, make_env
from vias.home.tasks import HELDOUT, PAPER, PROTOCOLS, TASKS, check_protocol
from vias.methods import METHODS, get_method


def field_type(annotation) -> tuple[type, bool]:
    """(the type of a config field, whether None is allowed): ``int | None`` -> (int, True)."""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        return args[0], True
    return annotation, False


def _help(text: str, **kwargs) -> Any:
    return field(metadata={"help": text}, **kwargs)


# A field that a saved config lacks was written by code from before the field: it means what
# that code did, not today's default (a run of that code must not pass for one of today's).
VIS_PRIORS = ("network", "critic")
VIS_TRUST_MEASURES = ("fit-consistency", "agreement")
SHAPING_BEFORE_IT_EXISTED = {"vis_trust": False, "vis_averaging": 0.0, "vis_collect_patience": None,
                             "vis_prior": "network"}


@dataclass
class ShapingConfig:
    query_every: int | None = _help(
        "environment steps between critic queries during training; default: derived from "
        "the instance's optimal plan length (query_fraction x length)",
        default=None,
    )
    query_fraction: float = _help(
        "query interval as a fraction of the optimal plan length (8 steps -> every 4)",
        default=0.5,
    )
    rs_eta: float = _help("reward shaping: r + eta * rating (rating in -1, 0, +1)", default=0.1)
    vis_observations: int = _help(
        "VIS: observations collected before training (the more answers, the more of the "
        "critic's noise the fit averages away; docs/results/critic-quality.md)",
        default=3000,
    )
    vis_epsilon: float = _help(
        "VIS: the collecting agent acts at random with this probability, else greedily on "
        "the critic's values (1: a purely random agent)",
        default=0.5,
    )
    vis_episode_steps: int | None = _help(
        "VIS: the collecting agent starts a new instance after this many steps (more "
        "instances, fewer observations each); default: the episode's step limit",
        default=None,
    )
    vis_updates: int = _help("VIS: pre-training updates on the collected pairs", default=1500)
    vis_rounds: int = _help(
        "VIS: rounds of collecting and pre-training; every round after the first collects "
        "vis_round_observations new observations with the pre-trained agent itself (greedy "
        "on its Q, at random with probability vis_round_epsilon), asks the critic about "
        "them and pre-trains on all of D_init again (1: the paper's single collection)",
        default=5,
    )
    vis_round_observations: int = _help(
        "VIS: new observations per later round (each round runs vis_updates x this / "
        "vis_observations updates)",
        default=1000,
    )
    vis_round_epsilon: float = _help(
        "VIS: probability of a random action of the agent collecting in later rounds",
        default=0.2,
    )
    vis_batch: int = _help("VIS: observations per pre-training update", default=64)
    vis_trust: bool = _help(
        "VIS: once f is fitted, every fitted value v becomes prior + trust (v - prior) (and "
        "D_init's targets likewise), trust = exp(-(e / trust_tolerance)^2) from the fitted "
        "values' own Bellman residual e over the collection (the fit averages noise away, "
        "not bias), prior the fresh network's mean value: each state's ranking is kept, and "
        "values that are not returns move the network only as far as they are trusted "
        "(false: the fit as it is, the paper)",
        default=True,
    )
    vis_prior: str = _help(
        "VIS, with vis_trust: the value the fit shrinks towards, \"critic\" (the critic's "
        "mean answer over D_init: an untrusted ranking drops, the level of the answers "
        "stays) or \"network\" (the fresh network's mean Q over D_init: an untrusted critic "
        "leaves the values TD starts from)",
        default="critic",
    )
    vis_trust_measure: str = _help(
        "VIS, with vis_trust: what the shrink's trust is measured by, \"fit-consistency\" "
        "(the fitted values' own Bellman residual, above) or \"agreement\" (the rank "
        "correlation of the critic's answers with the returns of VIS's own collection, as "
        "critic_trust = agreement weighs it: a ranking that does not go against the returns "
        "is kept whole)",
        default="fit-consistency",
    )
    vis_averaging: float = _help(
        "VIS: tau of a Polyak average of the weights over all of VIS's updates (the plain "
        "mean of the first 1 / tau), which VIS ends with (the greedy policy at step 0 and "
        "training start from it; the later rounds still collect with the latest weights), "
        "in [0, 1] (0: the last update's weights, as the paper)",
        default=0.01,
    )
    vis_patience: int | None = _help(
        "VIS: a round's pre-training stops when the Eq. 3 loss on a held-out slice of D_init "
        "has not fallen for this many updates (vis_updates stays the cap); default: no "
        "early stop",
        default=None,
    )
    vis_holdout: float = _help(
        "VIS, with vis_patience: share of D_init's observations held out from pre-training "
        "to measure the loss on, in (0, 0.5]",
        default=0.1,
    )
    vis_check_every: int = _help(
        "VIS, with vis_patience: updates between two measurements of the held-out loss",
        default=25,
    )
    vis_min_improvement: float = _help(
        "VIS, with vis_patience: the relative fall of the held-out loss below its best that "
        "counts as still learning, in [0, 1)",
        default=0.0,
    )
    vis_collect_patience: int | None = _help(
        "VIS: a collection stops when this many steps in a row brought no new observation "
        "(else at its target or after 50 steps per observation; none: never early). A later "
        "round whose agent has met every state its policy reaches would else walk its whole "
        "budget: half of a run's CPU on Setup Table and Turn on TV (docs/design/run-time.md)",
        default=1000,
    )
    demos: str | None = _help(
        "VIS: a JSONL file of demonstration transcripts to collect observations from "
        "instead of a random agent",
        default=None,
    )

    def validate(self) -> None:
        if self.query_every is not None and self.query_every < 1:
            raise ValueError(f"query_every must be >= 1, got {self.query_every}")
        if not 0 < self.query_fraction <= 4:
            raise ValueError(f"query_fraction must be in (0, 4], got {self.query_fraction}")
        for name in ("vis_observations", "vis_updates", "vis_batch", "vis_rounds",
                     "vis_round_observations", "vis_check_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("vis_patience", "vis_collect_patience"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.vis_min_improvement < 1.0:
            raise ValueError("vis_min_improvement must be in [0, 1), got "
                             f"{self.vis_min_improvement}")
        if self.vis_trust_measure not in VIS_TRUST_MEASURES:
            raise ValueError("vis_trust_measure must be one of "
                             f"{', '.join(VIS_TRUST_MEASURES)}, got {self.vis_trust_measure!r}")
        if self.vis_prior not in VIS_PRIORS:
            raise ValueError(f"vis_prior must be one of {', '.join(VIS_PRIORS)}, "
                             f"got {self.vis_prior!r}")
        if not 0.0 <= self.vis_averaging <= 1.0:
            raise ValueError(f"vis_averaging must be in [0, 1], got {self.vis_averaging}")
        if not 0 < self.vis_holdout <= 0.5:
            raise ValueError(f"vis_holdout must be in (0, 0.5], got {self.vis_holdout}")
        if self.vis_episode_steps is not None and self.vis_episode_steps < 1:
            raise ValueError(f"vis_episode_steps must be >= 1, got {self.vis_episode_steps}")
        for name in ("vis_epsilon", "vis_round_epsilon"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.demos is not None and not Path(self.demos).is_file():
            raise ValueError(f"demos file not found: {self.demos}")


VIS_FIELDS = tuple(f.name for f in dataclasses.fields(ShapingConfig)
                   if f.name.startswith("vis_") or f.name == "demos")


@dataclass
class RunConfig:
    task: str = _help(f"task: {', '.join(TASKS)}, a text game: {', '.join(GAME_TASK_FORMS)}, or "
                      "a registered environment's (vias tasks --list)", default="setup-table")
    method: str = _help(f"method: {', '.join(METHODS)}", default="tdqn")
    critic: str = _help(
        "critic spec: minilm, oracle[:SIGMA], openai:MODEL, llamacpp[:PATH.gguf], random, "
        "constant:C",
        default="minilm",
    )
    seed: int = _help("seed of every random generator of the run", default=0)
    steps: int = _help("environment steps of training", default=20_000)
    eval_every: int = _help("environment steps between evaluations", default=1_000)
    eval_episodes: int = _help("greedy episodes per evaluation (test instances)", default=10)
    checkpoint_every: int = _help("environment steps between checkpoints", default=2_000)
    protocol: str = _help(
        f"{' or '.join(PROTOCOLS)}: paper (the paper's: one fixed home per task, training and "
        "evaluation instances from the same distribution) or heldout (a fresh home per "
        "instance, evaluation on held-out homes and goal combinations)",
        default=PAPER,
    )
    home_seed: int = _help("paper protocol: the seed of the one generated home", default=0)
    scene: str | None = _help(
        "a VirtualHome scene graph JSON instead of generated homes", default=None
    )
    max_episode_steps: int | None = _help(
        "step limit of an episode; default: the task's (vias tasks)", default=None
    )
    critic_options: dict[str, Any] = field(default_factory=dict, metadata={
        "flag": "critic-option",
        "help": "an option of the critic, KEY=VALUE (repeatable), e.g. "
                "base_url=http://127.0.0.1:8080/v1 or mode=yesno; help=1 lists the critic's keys",
    })
    critic_budget: int | None = _help(
        "the most queries the run may send to the critic (cache hits are free); past it "
        "f is unknown, as for steps where the critic is not asked",
        default=None,
    )
    critic_cost_budget: float | None = _help(
        "the most the run's critic queries may cost, in the currency of its prices "
        "(price_input / price_output, or vias's list prices of known models)",
        default=None,
    )
    critic_offline: bool = _help("answer critic queries only from the cache", default=False)
    critic_cache: str | None = _help("critic cache file (default: the user cache)", default=None)
    vis_share: str | None = _help(
        "a folder where runs that would repeat the same VIS pre-training (TDQN+VIS and "
        "TDQN+VIAS of one task, critic and seed) share it; a sweep uses its own",
        default=None,
    )
    agent: AgentConfig = field(default_factory=AgentConfig)
    shaping: ShapingConfig = field(default_factory=ShapingConfig)

    def validate(self) -> None:
        check_task(self.task)
        method = get_method(self.method)
        if self.steps < 0:
            raise ValueError(f"steps must be >= 0, got {self.steps}")
        for name in ("eval_every", "eval_episodes", "checkpoint_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        check_protocol(self.protocol)
        if self.home_seed < 0:
            raise ValueError(f"home_seed must be >= 0, got {self.home_seed}")
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise ValueError("max_episode_steps must be >= 1")
        if self.scene is not None and not Path(self.scene).is_file():
            raise ValueError(f"scene file not found: {self.scene}")
        if method.uses_critic and not self.critic:
            raise ValueError(f"method {self.method} needs a critic: pass --critic")
        if method.uses_critic:
            self._validate_critic_options()
        self.agent.validate()
        self.shaping.validate()

    def _validate_critic_options(self) -> None:
        from vias.critics.options import check_options, has_prices

        self.critic_options = check_options(self.critic, self.critic_options)
        if self.critic_budget is not None and self.critic_budget < 1:
            raise ValueError(f"critic_budget must be >= 1 query, got {self.critic_budget}")
        if self.critic_cost_budget is not None:
            if not self.critic_cost_budget > 0:
                raise ValueError(f"critic_cost_budget must be > 0, got {self.critic_cost_budget}")
            if not has_prices(self.critic, self.critic_options):
                raise ValueError(
                    f"--critic-cost-budget needs prices for {self.critic}: pass "
                    "--critic-option price_input=P --critic-option price_output=P (per million "
                    "prompt / completion tokens), or use --critic-budget QUERIES")

    def make_env(self, split: str, max_steps: int | None = None):
        """An environment of this run's task, protocol and scene (``max_steps``: a step
        limit other than the run's)."""
        return make_env(self.task, split, max_steps=max_steps or self.max_episode_steps,
                        scene=self.scene, protocol=self.protocol, home_seed=self.home_seed)

    @property
    def uses_critic(self) -> bool:
        return get_method(self.method).uses_critic

    def answer_options(self) -> dict[str, Any]:
        """The critic options that change its answers (none for a method without a critic)."""
        if not self.uses_critic or not self.critic_options:
            return {}
        from vias.critics.options import answer_options

        return answer_options(self.critic, self.critic_options)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def identity(self) -> dict[str, Any]:
        """The settings that determine the results (what must match to resume)."""
        data = self.to_dict()
        if not self.uses_critic:
            data["critic"] = None
        data.pop("critic_offline")
        data.pop("critic_cache")
        data.pop("vis_share")
        # what only the server and the bill see cannot change the results; a budget may, but
        # a resumed run may be given a larger one (it goes on with what it has spent)
        for name in ("critic_budget", "critic_cost_budget"):
            data.pop(name)
        data.pop("critic_options")
        answers = self.answer_options()
        if answers:  # configs without options keep the identity they had before options
            data["critic_options"] = answers
        if not get_method(self.method).vis:  # what only VIS reads cannot change its results
            for name in VIS_FIELDS:
                data["shaping"].pop(name)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        data = dict(data)
        data.setdefault("protocol", HELDOUT)  # written before protocols existed
        agent = AgentConfig(**data.pop("agent", {}))
        shaping = {**SHAPING_BEFORE_IT_EXISTED, **data.pop("shaping", {})}
        shaping = ShapingConfig(**shaping)
        return cls(**data, agent=agent, shaping=shaping)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)
