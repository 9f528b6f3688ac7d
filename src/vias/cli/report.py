"""`vias report`: figures and tables of a folder of runs (the paper's Figure 2 and Table 2)."""

from __future__ import annotations

from pathlib import Path

from vias.cli import UsageError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "report",
        help="Figure 2, Table 2, sample efficiency, aggregate statistics (rliable) and critic "
        "usage of a folder of runs",
        description="Write report.md, a self-contained report.html, PNG/SVG figures and "
        "summary.json for the runs under RUNS (sub-folders with their own sweep.json, such "
        "as ablation sweeps, get sections of their own).",
    )
    parser.add_argument("runs", help="a folder of run folders (what `vias sweep --out` made)")
    parser.add_argument("--out", help="where the report goes (default: RUNS/report)")
    parser.add_argument("--include-unfinished", action="store_true",
                        help="use unfinished runs too (their curves so far)")
    parser.add_argument("--keep-data", action="store_true",
                        help="also copy the runs' configs, metrics and results (no checkpoints)"
                        " to OUT/data, from which `vias report` can rebuild the report")
    parser.add_argument("--quiet", action="store_true",
                        help="print only the report path and the runs that cannot be read")
    parser.set_defaults(func=run)


def run(args) -> int:
    from vias.experiments.report import ReportError, write_report

    root = Path(args.runs)
    if not root.is_dir():
        raise UsageError(f"{root} is not a folder")
    out = Path(args.out) if args.out else root / "report"
    try:
        result = write_report(root, out, include_unfinished=args.include_unfinished,
                              keep_data=args.keep_data)
    except ReportError as error:
        raise UsageError(str(error)) from None
    if not args.quiet:
        for text in (result.efficiency_text(), result.statistics_text()):
            if text:
                print(text)
                print()
        for section in result.summary["sections"]:
            if section["missing"]:
                print(f"{section['title']}: {len(section['missing'])} run(s) missing, "
                      "unfinished or unreadable (listed in the report)")
    for damaged in result.damaged:  # named even with --quiet: they are not in the figures
        print(f"cannot read {damaged.path}: {damaged.problem}; left out of the report")
    print(f"report: {result.html} (and {result.markdown.name}, figures, summary.json)")
    if not result.readable:
        what = (f"none of the {len(result.damaged)} run folder(s) under {root} can be read "
                "(listed above)" if result.damaged else
                f"no run folder (with a config.json) under {root}")
        raise UsageError(f"{what}; point `vias report` at the --out folder of `vias sweep` "
                         "or `vias train`")
    return 0
