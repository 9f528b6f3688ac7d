"""The methods the paper compares (Section 5.2), and what each switches on.

- ``tdqn``: Template-DQN alone.
- ``tdqn-rs``: reward shaping by the critic's rating of the executed action (Chu et al. 2023).
- ``tdqn-vis``: value initialization shaping, pre-training Q on critic values (Eq. 3).
- ``tdqn-vas``: value adaptive shaping, the critic's values in the TD loss (Eq. 4, 5).
- ``tdqn-vias``: both (the paper's method).
- ``tdqn-vias-rs``: VIAS with reward shaping on top (the paper's future work).
- ``llm-greedy``: act by the critic's argmax, no learning (what the critic alone achieves).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Method:
    name: str
    title: str
    vis: bool = False
    vas: bool = False
    rs: bool = False
    learns: bool = True

    @property
    def uses_critic(self) -> bool:
        return self.vis or self.vas or self.rs or not self.learns

    @property
    def asks_in_training(self) -> bool:
        """Whether training steps use the critic's answers (VAS's f, RS's rating); VIS alone
        asks only before training."""
        return self.learns and (self.vas or self.rs)


METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("tdqn", "TDQN"),
        Method("tdqn-rs", "TDQN+RS", rs=True),
        Method("tdqn-vis", "TDQN+VIS", vis=True),
        Method("tdqn-vas", "TDQN+VAS", vas=True),
        Method("tdqn-vias", "TDQN+VIAS", vis=True, vas=True),
        Method("tdqn-vias-rs", "TDQN+VIAS+RS", vis=True, vas=True, rs=True),
        Method("llm-greedy", "LLM-greedy", learns=False),
    )
}
PAPER_METHODS = ("tdqn", "tdqn-rs", "tdqn-vis", "tdqn-vas", "tdqn-vias")


def get_method(name: str) -> Method:
    if name not in METHODS:
        raise ValueError(f"unknown method {name!r}: use one of {', '.join(METHODS)}")
    return METHODS[name]
