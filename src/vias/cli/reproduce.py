"""`vias reproduce`: the paper's experiment end to end (sweep + report)."""

from __future__ import annotations

import time

from vias.cli import UsageError
from vias.cli.sweep import add_critic_arguments
from vias.home.tasks import PAPER, PROTOCOLS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiment and write its report (--quick: about 8 minutes)",
        description="--quick: on Setup Table, 3 seeds, short runs: TDQN, TDQN+VIAS with the "
        "embedded critic (--critic, default minilm) and TDQN+VIAS with the planner oracle at "
        "noise 0.05 (not a language model), LLM-greedy as reference (about 8 minutes on 2 "
        "cores). "
        "Without --quick: the paper's Figure 2 grid (3 tasks x 5 methods x 10 seeds x 20000 "
        "steps, 30 evaluation episodes every 1000 steps), with TDQN+VIAS and LLM-greedy "
        "with oracle:0.05, oracle:0.1 and random beside it, run seed by seed (about 19 CPU "
        "hours: 9-10 hours on 2 cores; --dry-run estimates it on this machine). "
        "--set batch_size=64 --set critic_trust=consistency --set vis_prior=network gives "
        "the committed grid of docs/results/paper exactly. "
        "Reruns skip finished runs and resume interrupted ones.",
    )
    parser.add_argument("--quick", action="store_true",
                        help="the 8-minute version (Setup Table, 3 seeds x 6,000 steps)")
    parser.add_argument("--out", help="runs folder (default runs/reproduce-quick with "
                        "--quick, runs/reproduce without)")
    parser.add_argument("--critic", default="minilm", help="critic spec (default minilm); "
                        "--quick adds oracle:0.05 beside it")
    parser.add_argument("--protocol", choices=PROTOCOLS, default=PAPER,
                        help="paper (default: one fixed home per task, as the paper) or "
                        "heldout (held-out homes and goal combinations)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="FIELD=VALUE",
                        help="a RunConfig / AgentConfig / ShapingConfig field for every run "
                        "(repeatable), e.g. --set batch_size=64")
    parser.add_argument("--device", help="where the runs' networks run: cpu, cuda, cuda:N or "
                        "auto (a GPU when torch sees one); default: cpu (AgentConfig.device)")
    parser.add_argument("--dry-run", action="store_true",
                        help="list the runs, what a rerun would do with each, their estimated "
                        "CPU hours on this machine and critic queries; run nothing")
    parser.add_argument("--workers", type=int, help="runs at a time (default: CPU count)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--address", help="ray: cluster address")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    add_critic_arguments(parser)
    parser.set_defaults(func=run)


def overrides_from_args(args) -> dict:
    """The --set and --device fields, checked as `vias sweep` checks them (UsageError)."""
    from vias.cli.sweep import parse_assignment, parse_value
    from vias.experiments.grid import SweepError, flatten_overrides

    overrides = {}
    for text in args.overrides:
        name, value = parse_assignment(text)
        overrides[name] = parse_value(value)
    if args.device:
        overrides["device"] = args.device
    try:
        return flatten_overrides(overrides)
    except SweepError as error:
        raise UsageError(f"--set: {error}") from None


def critic_settings(args) -> dict:
    """The --critic-option pairs and the budgets, for the runs of --critic only."""
    from vias.cli.sweep import critic_arguments

    data: dict = {}
    critic_arguments(args, data)
    options, budgets = data.get("critic") or {}, data.get("overrides") or {}
    return {"critic_options": options, "critic_settings": budgets} if options or budgets else {}


def plan_from_args(args):
    from vias.experiments.grid import SweepError
    from vias.experiments.reproduce import full_plan, quick_plan

    overrides = overrides_from_args(args)
    try:
        return (quick_plan if args.quick else full_plan)(args.out, args.critic, args.protocol,
                                                         overrides, **critic_settings(args))
    except SweepError as error:
        raise UsageError(str(error)) from None


def command_line(args, plan) -> str:
    """The `vias reproduce` command that runs this plan again."""
    import shlex

    words = ["vias", "reproduce", *(["--quick"] if args.quick else []), "--out", str(plan.out)]
    if args.critic != "minilm":
        words += ["--critic", args.critic]
    if args.protocol != PAPER:
        words += ["--protocol", args.protocol]
    for text in args.overrides:
        words += ["--set", text]
    for text in args.critic_option:
        words += ["--critic-option", text]
    for name in ("critic_budget", "critic_cost_budget"):
        if getattr(args, name) is not None:
            words += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    if args.device:
        words += ["--device", args.device]
    return shlex.join(words)


def run(args) -> int:
    from vias.cli.sweep import check_device_flag, printer, show_critic_options
    from vias.experiments.report import write_report
    from vias.experiments.sweep import format_duration, run_sweep

    if show_critic_options([args.critic], args.critic_option):
        return 0
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be >= 1")
    plan = plan_from_args(args)
    if args.device:
        check_device_flag(args.device, quiet=args.quiet)
    if args.dry_run:
        return dry_run(plan, args.workers)
    started = time.perf_counter()
    print(f"reproduce ({plan.description}): {len(plan.runs())} run(s) under {plan.out}",
          flush=True)
    command = command_line(args, plan)
    summary = run_sweep(plan.parts, plan.out, workers=args.workers, backend=args.backend,
                        address=args.address, progress=printer(args.quiet),
                        runs=plan.runs())
    print(summary.line())
    report = write_report(plan.out, plan.out / "report",
                          command=f"vias report {plan.out} --out {plan.out / 'report'}",
                          extra_commands=[command])
    print()
    print(report.efficiency_text())
    print()
    for run_path, error in summary.failed.items():
        print(f"failed: {run_path}: {error}")
    for damaged in report.damaged:
        print(f"cannot read {damaged.path}: {damaged.problem}; left out of the report")
    print(f"report: {report.html} ({report.markdown}); total "
          f"{format_duration(time.perf_counter() - started)}")
    return 0 if summary.ok else 1


def dry_run(plan, workers: int | None) -> int:
    """Each run's state and estimated CPU cost, then the totals: nothing runs."""
    import os

    from vias.cli.sweep import STATES, run_state, state_counts_line
    from vias.experiments import estimate
    from vias.experiments.grid import is_language_model
    from vias.experiments.sweep import format_duration

    runs = plan.runs()
    print(f"reproduce ({plan.description}): {len(runs)} run(s) under {plan.out}", flush=True)
    states = [run_state(plan.out, run) for run in runs]
    left_share = {"finished": 0.0, "elsewhere": 0.0, "clash": 0.0, "new": 1.0}
    shares = [left_share.get(state) for state, _ in states]
    shares = [1.0 - estimate.done_fraction(plan.out / run.path, run.config)  # to resume
              if share is None else share for run, share in zip(runs, shares, strict=True)]
    rates, seconds = None, {}
    if any(shares):
        print("calibrating (a short TDQN run of the default agent in this process) ...",
              flush=True)
        rates = estimate.calibrate()
        seconds = estimate.plan_seconds(runs, rates)
    counts = dict.fromkeys(STATES, 0)
    left = ran = 0.0
    queries: dict[str, int] = {}
    for run, (state, note), share in zip(runs, states, shares, strict=True):
        counts[state] += 1
        cost = f"  ~{format_duration(seconds[run.path] * share)} CPU" if share else ""
        if state == "finished" and (spent := estimate.recorded_seconds(plan.out / run.path)):
            ran += spent
            cost = f"  ran {format_duration(spent)} CPU"
        print(f"{state:<9} {run.path}{cost}{note}")
        if share:
            left += seconds[run.path] * share
            if run.critic is not None:
                asked = round(estimate.critic_queries(run.config) * share)
                queries[run.critic] = queries.get(run.critic, 0) + asked
    print(state_counts_line(counts, len(runs), plan.out))
    if ran:
        print(f"the finished runs took {ran / 3600:.1f} CPU hours (their result.json)")
    if rates is None:
        print("nothing left to run")
        return 0
    cores = max(1, workers or os.cpu_count() or 1)
    print(f"estimated CPU time left: {left / 3600:.1f} CPU hours, about "
          f"{format_duration(left / cores)} on {cores} worker(s) (an estimate: {rates.line()} "
          "measured now, priced per phase by vias.experiments.estimate; load moves it)")
    for critic, asked in queries.items():
        kind = "language model" if is_language_model(critic) else "not a language model"
        print(f"critic {critic} ({kind}): about {asked} queries left (estimated; the cache "
              "answers those asked before)")
    return 0
