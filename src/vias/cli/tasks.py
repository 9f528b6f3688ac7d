"""`vias tasks`: how hard each task is under each protocol, measured; with ``--list``, every
registered environment's task names."""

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
    parser.add_argument("--list", action="store_true",
                        help="list the task names of every registered environment (built-in "
                        "and installed through the vias.envs entry points) and stop")
    parser.add_argument("--json", action="store_true", help="print one JSON list")
    parser.set_defaults(func=run)


def list_tasks(as_json: bool) -> int:
    from vias.games import plugin_failures, registered_tasks

    rows = [{"name": entry.name, "forms": list(entry.forms), "package": entry.package,
             "title": entry.title if isinstance(entry.title, str) else "(per task)",
             "gym_id": entry.gym_id} for entry in registered_tasks().values()]
    failures = plugin_failures()
    if as_json:
        print(json.dumps({"tasks": rows, "failed_plugins": failures}))
        return 0
    print(f"{'task':24s} {'package':16s} title")
    for row in rows:
        for form in row["forms"]:
            print(f"{form:24s} {row['package']:16s} {row['title'] or ''}")
    for line in failures:
        print(f"not loaded: {line}")
    return 0


def run(args) -> int:
    from vias.home.survey import format_surveys, survey_task

    if args.list:
        return list_tasks(args.json)
    if args.episodes < 1:
        raise UsageError("--episodes must be >= 1")
    tasks = list(TASKS) if args.task == "all" else [args.task]
    from vias.games import find_entry

    others = [t for t in tasks if t not in TASKS and find_entry(t) is not None]
    if others:
        raise UsageError(f"{others[0]!r} is not a household task: vias tasks surveys those "
                         f"({', '.join(TASKS)}); vias tasks --list lists every task, "
                         f"vias play --task {others[0]} plays it")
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
