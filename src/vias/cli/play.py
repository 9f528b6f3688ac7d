"""`vias play`: play an episode in the terminal, watch the planner, or watch a learned policy."""

from __future__ import annotations

import sys

from vias.cli import UsageError
from vias.cli.options import add_protocol_arguments
from vias.games import GAME_TASK_FORMS, GameError, TextEnv, make_env
from vias.home import TASKS, SceneFormatError, SceneGraph, TaskError


def register(subparsers) -> None:
    parser = subparsers.add_parser("play", help="play or watch an episode in the terminal")
    parser.add_argument(
        "--task",
        help=f"one of {', '.join(TASKS)}, a text game ({', '.join(GAME_TASK_FORMS)}) or a "
        "registered environment's task (vias tasks --list) (default with --checkpoint: the "
        "task it was trained on)",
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
        help="who acts: you (numbered actions) or the optimal planner (a text game's own "
        "walkthrough)",
    )
    parser.add_argument("--checkpoint", help="a run folder: watch its learned policy act")
    parser.add_argument("--top", type=int, default=3, help="alternatives shown with --checkpoint")
    parser.set_defaults(func=run)


def env_of(args) -> TextEnv:
    try:
        scene = SceneGraph.load(args.scene) if args.scene else None
        return make_env(args.task, args.split, scene=scene, protocol=args.protocol,
                        home_seed=args.home_seed)
    except (TaskError, SceneFormatError, GameError, ValueError) as error:
        raise UsageError(str(error)) from None


def run(args) -> int:
    if args.checkpoint:
        from vias.cli.train import play_checkpoint

        return play_checkpoint(args)
    if not args.task:
        raise UsageError("--task is required (or --checkpoint to watch a learned policy)")
    env = env_of(args)
    _, info = env.reset(options={"instance_seed": args.seed})
    print(f"Optimal length: {info['instance']['optimal_length']}, step limit {env.max_steps}")
    done = False
    while not done:
        print()
        print(env.render())
        if args.policy == "planner":
            best = env.oracle_context().best_action_index()
            if best is None:
                print("the planner has no plan from here")
                return 1
            action = env.admissible_texts[best]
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


def _ask(env: TextEnv) -> str | None:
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
