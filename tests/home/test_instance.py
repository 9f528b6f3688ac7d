"""Task instances live apart from the tasks: the planner reads them, the tasks measure them
with the planner, and neither module imports the other in a circle."""

from __future__ import annotations

import ast
from pathlib import Path

import vias.home
from vias.home import get_task
from vias.home.instance import Predicate, TaskError, TaskInstance
from vias.home.planner import plan_length

HOME = Path(vias.home.__file__).parent


def _imported(module: str) -> set[str]:
    tree = ast.parse((HOME / f"{module}.py").read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_no_import_circle_between_planner_and_tasks():
    assert "vias.home.tasks" not in _imported("planner")  # not even for type checking
    assert "vias.home.tasks" not in _imported("instance")
    assert "vias.home.planner" not in _imported("instance")
    assert "vias.home.planner" in _imported("tasks")


def test_the_task_sets_what_its_planner_measured():
    instance = get_task("prepare-food").sample(7, protocol="paper")
    assert isinstance(instance, TaskInstance)
    assert instance.optimal_length == plan_length(instance, instance.initial)
    assert all(isinstance(p, Predicate) for p in instance.goal)
    assert issubclass(TaskError, ValueError) and vias.home.TaskError is TaskError
