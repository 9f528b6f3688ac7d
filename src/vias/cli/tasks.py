"""`vias tasks`: how hard each task is under each protocol, measured."""

from __future__ import annotations

import json

from vias.cli import UsageError
from vias.home.tasks import PROTOCOLS, TASKS, TaskError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "tasks",
        help="per task and protocol: random-policy success, optimal lengths, actions",
        description="Play train instances of every task with a uniform-random policy and "
        "print, per task and protocol, its success rate (what exploration alone finds), the "
        "optimal plan lengths, step limits, admissible actions per step and the distinct "
        "observations and goals met.",
    )
    parser.add_argument("--task", default="all", help=f"one of {', '.join(TASKS)}, or all")
    parser.add_argument("--protocol", choices=(*PROTOCOLS, "all"), default="all")
    parser.add_argument("--episodes", type=int, default=400,
                        help="random episodes per task and protocol (default 400)")
    parser.add_argument("--seed", type=int, default=0, help="first instance seed (default 0)")
    parser.add_argument("--home-seed", type=int, default=0,
                        help="paper protocol: the seed of the one generated home (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON list")
    parser.set_defaults(func=run)


def run(args) -> int:
    from vias.home.survey import format_surveys, survey_task

    if args.episodes < 1:
        raise UsageError("--episodes must be >= 1")
    tasks = list(TASKS) if args.task == "all" else [args.task]
    protocols = list(PROTOCOLS) if args.protocol == "all" else [args.protocol]
    try:
        surveys = [survey_task(task, protocol, args.episodes, args.seed, home_seed=args.home_seed)
                   for task in tasks for protocol in protocols]
    except TaskError as error:
        raise UsageError(str(error)) from None
    if args.json:
        print(json.dumps([s.as_dict() for s in surveys]))
    else:
        print(format_surveys(surveys))
    return 0
