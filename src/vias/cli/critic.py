"""`vias critic-eval`: measure a critic against the planner's exact Q*."""

from __future__ import annotations

import json

from vias.cli import UsageError
from vias.home import TASKS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "critic-eval",
        help="measure a critic against the planner's ground truth",
        description="Score sampled states of a task with a critic and compare with Q*: top-1 "
        "agreement, rank correlation, mean absolute error, cost per query.",
    )
    parser.add_argument("--critic", required=True, help="critic spec, e.g. minilm, oracle:0.2")
    parser.add_argument("--task", default="setup-table",
                        help=f"one of {', '.join(TASKS)}, or all")
    parser.add_argument("--states", type=int, default=200, help="states to score (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", choices=("train", "test"), default="test")
    parser.add_argument("--gamma", type=float, default=0.9)
    parser.add_argument("--cache", help="critic cache file (default: the user cache)")
    parser.add_argument("--critic-offline", action="store_true",
                        help="answer only from the cache")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args) -> int:
    from vias.critics.base import CriticError
    from vias.critics.evaluation import evaluate_critic
    from vias.critics.spec import make_critic

    if args.states < 1:
        raise UsageError("--states must be >= 1")
    tasks = list(TASKS) if args.task == "all" else [args.task]
    for task in tasks:
        if task not in TASKS:
            raise UsageError(f"unknown task {task!r}: use one of {', '.join(TASKS)} or all")
    try:
        critic = make_critic(args.critic, cache_path=args.cache, offline=args.critic_offline,
                             gamma=args.gamma)
    except CriticError as error:
        raise UsageError(str(error)) from None
    with critic:
        reports = [evaluate_critic(critic, task, args.states, args.seed, args.gamma, args.split)
                   for task in tasks]
    if args.json:
        payload = [r.as_dict() for r in reports]
        print(json.dumps(payload[0] if len(payload) == 1 else payload))
        return 0
    label = "" if critic.is_language_model else "  (not a language model)"
    print(f"critic {critic.name}{label}, {args.split} split, gamma {args.gamma}")
    print(f"{'task':14s} {'states':>6s} {'top1':>6s} {'spearman':>8s} {'mae':>6s} "
          f"{'s/query':>8s}")
    for r in reports:
        print(f"{r.task:14s} {r.states:6d} {r.top1:6.2f} {r.spearman:8.2f} {r.mae:6.3f} "
              f"{r.seconds_per_query:8.4f}")
    return 0
