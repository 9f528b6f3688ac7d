"""`vias reproduce`: the paper's experiment end to end (sweep + report)."""

from __future__ import annotations

import time

from vias.cli import UsageError
from vias.home.tasks import PAPER, PROTOCOLS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiment and write its report (--quick: a few minutes)",
        description="--quick: on Setup Table, 3 seeds, short runs: TDQN, TDQN+VIAS with the "
        "embedded critic (--critic, default minilm) and TDQN+VIAS with the planner oracle at "
        "noise 0.05 (not a language model), LLM-greedy as reference (a few minutes on 2 "
        "cores). "
        "Without --quick: the paper's Figure 2 grid (3 tasks x 5 methods x 10 seeds x 20000 "
        "steps, 30 evaluation episodes every 1000 steps), with TDQN+VIAS and LLM-greedy "
        "with oracle:0.05, oracle:0.1 and random beside it, run seed by seed (about 9 "
        "hours on 2 cores). Reruns skip finished runs and resume interrupted ones.",
    )
    parser.add_argument("--quick", action="store_true", help="the few-minute version")
    parser.add_argument("--out", help="runs folder (default runs/reproduce-quick with "
                        "--quick, runs/reproduce without)")
    parser.add_argument("--critic", default="minilm", help="critic spec (default minilm); "
                        "--quick adds oracle:0.05 beside it")
    parser.add_argument("--protocol", choices=PROTOCOLS, default=PAPER,
                        help="paper (default: one fixed home per task, as the paper) or "
                        "heldout (held-out homes and goal combinations)")
    parser.add_argument("--workers", type=int, help="runs at a time (default: CPU count)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--address", help="ray: cluster address")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(func=run)


def run(args) -> int:
    from vias.cli.sweep import printer
    from vias.experiments.grid import SweepError
    from vias.experiments.report import write_report
    from vias.experiments.reproduce import full_plan, quick_plan
    from vias.experiments.sweep import format_duration, merge_summaries, record_sweep, run_sweep

    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be >= 1")
    try:
        plan = (quick_plan if args.quick else full_plan)(args.out, args.critic, args.protocol)
    except SweepError as error:
        raise UsageError(str(error)) from None
    started = time.perf_counter()
    slices = plan.slices()
    print(f"reproduce ({plan.description}): {len(plan.runs())} run(s) under {plan.out}",
          flush=True)
    command = "vias reproduce" + (" --quick" if args.quick else "") + f" --out {plan.out}"
    if args.critic != "minilm":
        command += f" --critic {args.critic}"
    if args.protocol != PAPER:
        command += f" --protocol {args.protocol}"
    for part in slices:  # the report knows every run the plan expects from the start
        record_sweep(plan.out, part, part.expand(), part.command(plan.out))
    summaries = [run_sweep(part, plan.out, workers=args.workers, backend=args.backend,
                           address=args.address, progress=printer(args.quiet),
                           command=part.command(plan.out)) for part in slices]
    summary = merge_summaries(plan.out, summaries, time.perf_counter() - started)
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
