"""Action templates with up to two object slots, as in Template-DQN.

An action is a triple ``(template, arg0, arg1)``. Inside the simulator the arguments are
scene node ids (``NO_OBJECT`` for an unused slot); the agent sees them as ids over the
environment's fixed object vocabulary (``ObjectVocabulary``), where id 0 is "no object".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

NO_OBJECT = -1


@dataclass(frozen=True)
class Template:
    text: str  # with OBJ placeholders
    verb: str  # the VirtualHome script verb
    arity: int


TEMPLATES: tuple[Template, ...] = (
    Template("walk to OBJ", "walk", 1),
    Template("grab OBJ", "grab", 1),
    Template("put OBJ on OBJ", "putback", 2),
    Template("put OBJ in OBJ", "putin", 2),
    Template("open OBJ", "open", 1),
    Template("close OBJ", "close", 1),
    Template("switch on OBJ", "switchon", 1),
    Template("switch off OBJ", "switchoff", 1),
    Template("plug in OBJ", "plugin", 1),
    Template("sit on OBJ", "sit", 1),
    Template("stand up", "standup", 0),
)
TEMPLATE_INDEX = {template.text: index for index, template in enumerate(TEMPLATES)}
WALK, GRAB, PUT_ON, PUT_IN, OPEN, CLOSE, SWITCH_ON, SWITCH_OFF, PLUG_IN, SIT, STAND_UP = range(
    len(TEMPLATES)
)
TEMPLATE_ARITY: tuple[int, ...] = tuple(template.arity for template in TEMPLATES)


class Action(NamedTuple):
    template: int
    arg0: int = NO_OBJECT
    arg1: int = NO_OBJECT


def render(action: Action, names: dict[int, str]) -> str:
    """'put the plate on the kitchentable' from (PUT_ON, plate_id, table_id)."""
    words = TEMPLATES[action.template].text.split()
    args = iter(a for a in (action.arg0, action.arg1) if a != NO_OBJECT)
    return " ".join(f"the {names[next(args)]}" if word == "OBJ" else word for word in words)


def script_line(action: Action, classes: dict[int, str]) -> str:
    """VirtualHome program line: '[putback] <plate> (257) <kitchentable> (226)'."""
    parts = [f"[{TEMPLATES[action.template].verb}]"]
    for arg in (action.arg0, action.arg1):
        if arg != NO_OBJECT:
            parts.append(f"<{classes[arg]}> ({arg})")
    return " ".join(parts)


class ObjectVocabulary:
    """The fixed list of object names the agent's argument heads range over.

    Index 0 is the empty slot. Names are the display names the simulator gives objects:
    a class name, or a class name with a number when several instances share a class
    (see ``vias.home.world.display_names``).
    """

    def __init__(self, names: list[str]):
        unique = sorted(set(names) - {""})
        self.names: tuple[str, ...] = ("", *unique)
        self.index = {name: position for position, name in enumerate(self.names)}

    def __len__(self) -> int:
        return len(self.names)

    def id_of(self, name: str) -> int:
        try:
            return self.index[name]
        except KeyError:
            raise KeyError(
                f"object name {name!r} is not in this environment's vocabulary"
            ) from None
