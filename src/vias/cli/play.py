"""`vias play`: play an episode in the terminal, watch the planner, or watch a learned policy."""

from __future__ import annotations

import sys

from vias.cli import UsageError
from vias.cli.options import add_protocol_arguments
from vias.home import TASKS, SceneFormatError, SceneGraph, TaskError
from vias.home.env import HouseholdEnv
from vias.home.planner import plan


def register(subparsers) -> None:
    parser = subparsers.add_parser("play", help="play or watch an episode in the terminal")
    parser.add_argument(
        "--task",
        help=f"one of {', '.join(TASKS)} (default with --checkpoint: the task it was trained on)",
    )
    parser.add_argument("--seed", type=int, default=0, help="instance seed (default 0)")
    parser.add_argument("--split", choices=("train", "test"), default="test")
    add_protocol_arguments(parser)
    parser.add_argument(
        "--scene", help="a VirtualHome scene graph JSON instead of a generated home"
    )
    parser.add_argument(
        "--policy",
        choices=("human", "planner"),
        default="human",
        help="who acts: you (numbered actions) or the optimal planner",
    )
    parser.add_argument("--checkpoint", help="a run folder: watch its learned policy act")
    parser.add_argument("--top", type=int, default=3, help="alternatives shown with --checkpoint")
    parser.set_defaults(func=run)


def make_env(args) -> HouseholdEnv:
    try:
        scene = SceneGraph.load(args.scene) if args.scene else None
        return HouseholdEnv(args.task, split=args.split, scene=scene, protocol=args.protocol,
                            home_seed=args.home_seed)
    except (TaskError, SceneFormatError, ValueError) as error:
        raise UsageError(str(error)) from None


def run(args) -> int:
    if args.checkpoint:
        from vias.cli.train import play_checkpoint

        return play_checkpoint(args)
    if not args.task:
        raise UsageError("--task is required (or --checkpoint to watch a learned policy)")
    env = make_env(args)
    _, info = env.reset(options={"instance_seed": args.seed})
    print(f"Optimal length: {info['instance']['optimal_length']}, step limit {env.max_steps}")
    done = False
    while not done:
        print()
        print(env.render())
        if args.policy == "planner":
            action = env.instance.world.action_text(plan(env.instance, env.state)[0])
            print(f"> {action}")
        else:
            action = _ask(env)
            if action is None:
                return 0
        _, _, terminated, truncated, info = env.step(action)
        if info["program"]:
            print(f"  program: {info['program']}")
        if info["feedback"]:
            print(f"  {info['feedback']}")
        done = terminated or truncated
    outcome = "success" if info["success"] else "out of steps"
    print(f"\n{outcome} after {info['steps']} steps (optimal {info['instance']['optimal_length']})")
    return 0


def _ask(env: HouseholdEnv) -> str | None:
    while True:
        try:
            answer = input("action number or text (q to quit): ").strip()
        except EOFError:
            return None
        if answer.lower() in ("q", "quit", "exit"):
            return None
        if answer.isdigit() and 1 <= int(answer) <= len(env.admissible_texts):
            return env.admissible_texts[int(answer) - 1]
        if answer:
            return answer
        print("type a number from the list, or an action", file=sys.stderr)
