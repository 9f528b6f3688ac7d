"""`vias plan`: the planner's optimal plan for one task instance."""

from __future__ import annotations

import json
import sys

from vias.cli import UsageError
from vias.cli.options import add_protocol_arguments
from vias.games import GAME_TASK_FORMS, is_game_task
from vias.home import TASKS, SceneFormatError, SceneGraph, TaskError, get_task
from vias.home.planner import PlanBudgetExceeded, plan


def register(subparsers) -> None:
    parser = subparsers.add_parser("plan", help="print the optimal plan of a task instance")
    parser.add_argument("--task", required=True,
                        help=f"one of {', '.join(TASKS)}, or a text game "
                        f"({', '.join(GAME_TASK_FORMS)}: its walkthrough), or a registered "
                        "environment's task (its oracle's plan)")
    parser.add_argument("--seed", type=int, default=0, help="instance seed (default 0)")
    parser.add_argument("--split", choices=("train", "test"), default="train")
    add_protocol_arguments(parser)
    parser.add_argument(
        "--scene", help="a VirtualHome scene graph JSON instead of a generated home"
    )
    parser.add_argument("--shortest", action="store_true",
                        help="text games: also search the shortest plan (breadth-first over "
                        "the game's states; small games only)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def load_instance(args):
    try:
        task = get_task(args.task)
        scene = SceneGraph.load(args.scene) if args.scene else None
        return task.sample(args.seed, args.split, scene, args.protocol, args.home_seed)
    except (TaskError, SceneFormatError) as error:
        raise UsageError(str(error)) from None


def run(args) -> int:
    if is_game_task(args.task):
        from vias.cli.games import plan_game

        return plan_game(args)
    instance = load_instance(args)
    world = instance.world
    try:
        steps = plan(instance)
    except PlanBudgetExceeded as error:
        print(f"vias plan: {error}", file=sys.stderr)
        return 2
    result = {
        "task": instance.task,
        "seed": args.seed,
        "protocol": args.protocol,
        "goal": instance.goal_text,
        "solvable": steps is not None,
        "length": None if steps is None else len(steps),
        "plan": [world.action_text(a) for a in steps or []],
        "script": [world.action_script(a) for a in steps or []],
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"Task: {instance.task} (seed {args.seed}, {args.split} split, "
          f"{args.protocol} protocol)")
    print(f"Goal: {instance.goal_text}")
    if steps is None:
        print("No plan reaches the goal.")
        return 1
    print(f"Optimal plan, {len(steps)} steps:")
    for number, (text, line) in enumerate(zip(result["plan"], result["script"], strict=True), 1):
        print(f"  {number:2d}. {text:45s} {line}")
    return 0
