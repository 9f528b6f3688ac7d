"""`vias critic-eval`: measure a critic against the planner's exact Q*."""

from __future__ import annotations

import json

from vias.cli import UsageError
from vias.cli.options import add_protocol_arguments
from vias.games import GAME_TASK_FORMS, check_task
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
                        help=f"one of {', '.join(TASKS)}, or all, or a text game "
                        f"({', '.join(GAME_TASK_FORMS)}: against its walkthrough oracle), or a "
                        "registered environment's task (vias tasks --list)")
    parser.add_argument("--states", type=int, default=200, help="states to score (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--split", choices=("train", "test"), default="test")
    add_protocol_arguments(parser)
    parser.add_argument("--gamma", type=float, default=0.9)
    parser.add_argument("--cache", help="critic cache file (default: the user cache)")
    parser.add_argument("--critic-offline", action="store_true",
                        help="answer only from the cache")
    parser.add_argument("--critic-option", action="append", default=[], metavar="KEY=VALUE",
                        help="an option of the critic (repeatable), e.g. "
                        "base_url=http://127.0.0.1:8080/v1; help=1 lists the critic's keys")
    parser.add_argument("--curve", metavar="DIR",
                        help="a critic-quality curve (a report folder with critic-curve.json, "
                        "or the runs of `vias sweep --config critic-quality`): print where "
                        "this critic lands on it and the benefit over TDQN it predicts")
    parser.add_argument("--curve-method", default="tdqn-vias", choices=("tdqn-vias", "tdqn-vis"),
                        help="the method whose curve predicts (default tdqn-vias)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    parser.set_defaults(func=run)


def run(args) -> int:
    from vias.cli.sweep import show_critic_options
    from vias.critics.base import CriticError
    from vias.critics.evaluation import evaluate_critic
    from vias.critics.options import constructor_options, parse_pairs
    from vias.critics.spec import make_critic

    if show_critic_options([args.critic], args.critic_option):
        return 0
    try:
        options = constructor_options(args.critic, parse_pairs(args.critic_option))
    except CriticError as error:
        raise UsageError(str(error)) from None
    if args.states < 1:
        raise UsageError("--states must be >= 1")
    curve = load_curve_or_fail(args.curve) if args.curve else None
    tasks = list(TASKS) if args.task == "all" else [args.task]
    for task in tasks:
        try:
            check_task(task)
        except ValueError as error:
            raise UsageError(str(error)) from None
    try:
        critic = make_critic(args.critic, cache_path=args.cache, offline=args.critic_offline,
                             gamma=args.gamma, **options)
    except CriticError as error:
        raise UsageError(str(error)) from None
    with critic:
        reports = [evaluate_critic(critic, task, args.states, args.seed, args.gamma, args.split,
                                   protocol=args.protocol, home_seed=args.home_seed)
                   for task in tasks]
    predictions = {r.task: predictions_for(curve, r, args) for r in reports} if curve else {}
    if args.json:
        payload = [{**r.as_dict(), **({"curve": predictions[r.task]} if curve else {})}
                   for r in reports]
        print(json.dumps(payload[0] if len(payload) == 1 else payload))
        return 0
    label = "" if critic.is_language_model else "  (not a language model)"
    print(f"critic {critic.name}{label}, {args.protocol} protocol, {args.split} split, "
          f"gamma {args.gamma}")
    print(f"{'task':14s} {'states':>6s} {'top1':>6s} {'spearman':>8s} {'mae':>6s} "
          f"{'s/query':>8s}")
    for r in reports:
        print(f"{r.task:14s} {r.states:6d} {r.top1:6.2f} {r.spearman:8.2f} {r.mae:6.3f} "
              f"{r.seconds_per_query:8.4f}")
    for task, found in predictions.items():
        print(f"\non the critic-quality curve of {args.curve} ({task}, {args.curve_method}):")
        for line in found["lines"]:
            print(f"  {line}")
    return 0


def load_curve_or_fail(path: str):
    from vias.experiments.curve import CurveError, load_curve

    try:
        return load_curve(path)
    except CurveError as error:
        raise UsageError(str(error)) from None


def predictions_for(curve, report, args) -> dict:
    """Where a measured critic lands on a curve: by Spearman and by top-1."""
    from vias.experiments.curve import CurveError, predict

    found: dict = {"lines": [], "predictions": []}
    protocols = {p.protocol for p in curve if p.task == report.task}
    if protocols and report.protocol not in protocols:
        found["lines"].append(f"note: the curve was trained under the {', '.join(protocols)} "
                              f"protocol, this critic measured under {report.protocol}")
    for axis in ("spearman", "top1"):
        try:
            prediction = predict(curve, report.task, args.curve_method, axis,
                                 **{axis: getattr(report, axis)})
        except CurveError as error:
            found["lines"].append(str(error))
            continue
        found["lines"].append(prediction.describe())
        found["predictions"].append({"axis": axis, "quality": prediction.quality,
                                     "auc_gain": prediction.auc_gain,
                                     "final_gain": prediction.final_gain,
                                     "below": prediction.below.critic if prediction.below
                                     else None,
                                     "above": prediction.above.critic if prediction.above
                                     else None})
    return found
