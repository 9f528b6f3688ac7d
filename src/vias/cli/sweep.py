"""`vias sweep`: run a grid of task x method x critic x seed, skipping what has finished."""

from __future__ import annotations

import argparse
import sys

from vias.cli import UsageError
from vias.home.tasks import PROTOCOLS

EPILOG = """\
examples:
  vias sweep --tasks all --methods paper --critics minilm --seeds 0-9 --steps 20000 --out runs/
  vias sweep --config ablation-beta --out runs/          # a shipped config: runs/ablation-beta/
  vias sweep --config paper-grid --out runs/             # docs/results/paper's grid, exactly
  vias sweep --config my-sweep.yaml --out runs/ --backend ray --address auto

Run folders: OUT/[NAME/][VARIANT/]TASK/METHOD/CRITIC/seedN (CRITIC 'none' for TDQN).
A config file of several [[part]] tables (e.g. paper-grid) is several sweeps into one
folder, run as one job seed by seed; the flags apply to every part.
A rerun skips finished runs and resumes interrupted ones; runs that another process is
training (a second sweep, a `vias train`) are skipped as running elsewhere. The resolved
grid goes to OUT/[NAME/]sweep.json, one line per finished or failed run to sweep-log.jsonl.
"""


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "sweep",
        help="run task x method x critic x seed (local processes or Ray)",
        description="Run every run of a grid that has not finished, one process per run.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    grid = parser.add_argument_group("the grid (flags override the --config file)")
    grid.add_argument("--config", help="a TOML or YAML sweep file, or a shipped config name "
                      "(see --list-configs)")
    grid.add_argument("--tasks", help="'all' or a comma list (default: all)")
    grid.add_argument("--methods", help="'all', 'paper' or a comma list (default: paper)")
    grid.add_argument("--critics", help="comma list of critic specs (default: minilm)")
    grid.add_argument("--seeds", help="e.g. 0-9 or 0,2,5-7 (default: 0-9)")
    grid.add_argument("--steps", help="environment steps per run (default: 20000)")
    grid.add_argument("--set", dest="overrides", action="append", default=[],
                      metavar="FIELD=VALUE",
                      help="a RunConfig / AgentConfig / ShapingConfig field for every run "
                      "(repeatable), e.g. --set eval_every=500")
    grid.add_argument("--vary", action="append", default=[], metavar="FIELD=V1,V2",
                      help="one run per value of a field (repeatable: every combination)")
    grid.add_argument("--protocol", choices=PROTOCOLS,
                      help="paper (one fixed home, the paper's) or heldout (held-out homes); "
                      "the same as --set protocol=... (default: paper)")
    grid.add_argument("--baselines", help="methods run once without the --vary values")
    grid.add_argument("--name", help="put the runs under OUT/NAME/")
    add_critic_arguments(grid)
    run = parser.add_argument_group("running")
    run.add_argument("--out", help="the folder of the runs (required unless --list-configs)")
    run.add_argument("--workers", type=int, help="runs at a time (default: the CPU count; "
                     "with ray: the cluster's CPUs)")
    run.add_argument("--backend", choices=("local", "ray"), default="local",
                     help="local process pool (default) or Ray")
    run.add_argument("--address", help="ray: the cluster address (default: a local instance)")
    run.add_argument("--device", help="where the runs' networks run: cpu, cuda, cuda:N or "
                     "auto (a GPU when torch sees one); default: cpu (AgentConfig.device)")
    run.add_argument("--dry-run", action="store_true",
                     help="list the runs and what a sweep would do with each, run nothing")
    run.add_argument("--quiet", action="store_true", help="print the summary only")
    run.add_argument("--list-configs", action="store_true",
                     help="list the sweep configs that ship with vias")
    parser.set_defaults(func=run_command)


def add_critic_arguments(group) -> None:
    """--critic-option, --critic-budget and --critic-cost-budget of a command that runs a grid
    (the same meaning as `vias train`'s; every run of the grid gets them)."""
    group.add_argument("--critic-option", dest="critic_option", action="append", default=[],
                       metavar="KEY=VALUE",
                       help="an option of every critic of the grid (repeatable), e.g. "
                       "base_url=http://127.0.0.1:8080/v1; help=1 lists a critic's keys; "
                       "over the config file's [critic] table")
    group.add_argument("--critic-budget", type=int, metavar="QUERIES",
                       help="the most queries each run may send to its critic (cache hits "
                       "are free)")
    group.add_argument("--critic-cost-budget", type=float, metavar="AMOUNT",
                       help="the most each run's critic queries may cost (needs prices)")


def critic_arguments(args, data: dict) -> None:
    """The critic flags of ``args`` merged into the raw sweep mapping ``data``."""
    from vias.critics.base import CriticError
    from vias.critics.options import parse_pairs

    if args.critic_option:
        try:
            pairs = parse_pairs(args.critic_option)
        except CriticError as error:
            raise UsageError(str(error)) from None
        data["critic"] = {**dict(data.get("critic") or {}), **pairs}
    for name in ("critic_budget", "critic_cost_budget"):
        value = getattr(args, name, None)
        if value is not None:
            data["overrides"] = {**dict(data.get("overrides") or {}), name: value}


def show_critic_options(critics, pairs) -> bool:
    """Print the option tables of the critics when ``help`` is among ``pairs`` (KEY=VALUE)."""
    from vias.critics.options import HELP_KEY, describe_options

    if not any(p.partition("=")[0].strip().lower() == HELP_KEY for p in pairs):
        return False
    for spec in critics:
        print(describe_options(spec))
    return True


def parse_assignment(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise UsageError(f"expected FIELD=VALUE, got {text!r}")
    return name.strip(), value.strip()


def parse_value(text: str):
    import yaml

    try:
        return yaml.safe_load(text) if text else ""
    except yaml.YAMLError:
        return text


def spec_from_args(args):
    """The SweepSpec of the command line (and its --config file): (spec, file path)."""
    parts, path = parts_from_args(args)
    if len(parts) > 1:
        raise UsageError(f"{path} holds {len(parts)} sweeps ([[part]] tables)")
    return parts[0], path


def parts_from_args(args):
    """The sweeps of the command line: one, or one per [[part]] of its --config file, the
    flags over every part: (sweeps, file path)."""
    from vias.experiments.grid import (
        SweepError,
        part_mappings,
        read_sweep_file,
        resolve_config_path,
        sweep_parts,
    )

    try:
        path = None
        mappings: list[dict] = [{}]
        if args.config:
            path = resolve_config_path(args.config)
            mappings = part_mappings(read_sweep_file(path))
        mappings = [apply_flags(args, data) for data in mappings]
        name = args.name if args.name is not None else mappings[0].get("name")
        for data in mappings:  # the name is the top level's: every part runs into one folder
            data.pop("name", None)
        parts = sweep_parts({"part": mappings, **({"name": name} if name else {})})
    except SweepError as error:
        raise UsageError(str(error)) from None
    return parts, path


def apply_flags(args, data: dict) -> dict:
    """A sweep mapping with the command line's grid flags over it."""
    data = dict(data)
    for key in ("tasks", "methods", "critics", "seeds", "steps", "baselines"):
        value = getattr(args, key)
        if value is not None:
            data[key] = value
    if args.overrides or args.protocol or args.device:
        overrides = dict(data.get("overrides") or {})
        for text in args.overrides:
            name, value = parse_assignment(text)
            overrides[name] = parse_value(value)
        if args.protocol:
            overrides["protocol"] = args.protocol
        if args.device:
            overrides["device"] = args.device
        data["overrides"] = overrides
    if args.vary:
        vary = dict(data.get("vary") or {})
        for text in args.vary:
            name, value = parse_assignment(text)
            vary[name] = [parse_value(v.strip()) for v in value.split(",") if v.strip()]
        data["vary"] = vary
    critic_arguments(args, data)
    return data


def printer(quiet: bool):
    def show(event) -> None:
        if quiet:
            return
        print(event.line(), flush=True)

    return show


def run_command(args) -> int:
    from vias.experiments.grid import expand_parts, shipped_configs
    from vias.experiments.sweep import run_sweep, sweep_root

    if args.list_configs:
        for name, path in shipped_configs().items():
            print(f"{name:<28} {path}")
        return 0
    if show_critic_options((args.critics or "minilm").split(","), args.critic_option):
        return 0
    if not args.out:
        raise UsageError("--out is required")
    if args.workers is not None and args.workers < 1:
        raise UsageError("--workers must be >= 1")
    if args.device:
        check_device_flag(args.device, quiet=args.quiet)
    parts, path = parts_from_args(args)
    runs = expand_parts(parts)
    root = sweep_root(parts[0], args.out)
    if args.dry_run:
        return _dry_run(parts, runs, root)
    if args.backend == "ray":
        from vias.experiments.sweep import import_ray

        try:
            import_ray()
        except RuntimeError as error:
            raise UsageError(str(error)) from None
    if not args.quiet:
        print(f"sweep: {len(runs)} run(s) under {root} ({args.backend})", flush=True)
    summary = run_sweep(
        parts,
        args.out,
        workers=args.workers,
        backend=args.backend,
        address=args.address,
        progress=printer(args.quiet),
        config_file=str(path) if path else None,
    )
    print(summary.line())
    for run_path, error in summary.failed.items():
        print(f"  failed: {run_path}: {error}", file=sys.stderr)
    if summary.failed:
        print(f"  (tracebacks in {root / 'sweep-log.jsonl'})", file=sys.stderr)
    return 0 if summary.ok else 1


def check_device_flag(device: str, quiet: bool = False) -> None:
    """Refuse a --device that cannot run here; else say which device it is and why."""
    from vias.agent.runtime import describe_device

    try:
        line = describe_device(device)
    except ValueError as error:
        raise UsageError(f"--device: {error}") from None
    if not quiet:
        print(line, flush=True)


def run_state(root, run) -> tuple[str, str]:
    """What a sweep would do with ``run`` under ``root``: (finished / elsewhere / resume /
    new / clash, a note)."""
    from vias.train.folder import RunFolder, RunFolderError

    folder = RunFolder(root / run.path)
    if folder.config_path.is_file():  # what the sweep's triage fails: a changed config
        try:
            folder.prepare(run.config)  # writes nothing where config.json exists
        except RunFolderError as error:
            return "clash", f"  ({error})"
    if folder.finished:
        return "finished", ""
    holder = folder.holder()
    if holder:
        return "elsewhere", f"  (running elsewhere, pid {holder[0]})"
    return ("resume" if folder.has_checkpoint else "new"), ""


def state_counts_line(counts: dict[str, int], total: int, root) -> str:
    elsewhere = f"{counts['elsewhere']} running elsewhere, " if counts["elsewhere"] else ""
    clashes = (f", {counts['clash']} with another config (the sweep fails them)"
               if counts["clash"] else "")
    return (f"{total} run(s) under {root}: {counts['finished']} finished, {elsewhere}"
            f"{counts['resume']} to resume, {counts['new']} to start{clashes}")


STATES = ("finished", "elsewhere", "resume", "new", "clash")


def _dry_run(parts, runs, root) -> int:
    from vias.train.queries import cache_counts, estimate_queries

    counts = dict.fromkeys(STATES, 0)
    entries: dict[str, dict[str, int]] = {}  # per cache file
    total, cached, cost, priced = 0, 0, 0.0, True
    for run in runs:
        state, note = run_state(root, run)
        counts[state] += 1
        queries = ""
        if run.config.uses_critic and state != "finished":
            where = str(run.config.critic_cache)
            if where not in entries:
                entries[where] = cache_counts(run.config.critic_cache)
            estimate = estimate_queries(run.config, cache_entries=entries[where])
            total += estimate.total
            cached = max(cached, estimate.cached_up_to)  # one cache answers every run
            priced = priced and estimate.cost is not None
            cost += estimate.cost or 0.0
            queries = f"  (about {estimate.total} critic queries, {estimate.to_ask} to send)"
        print(f"{state:<9} {run.path}{note}{queries}")
    print(state_counts_line(counts, len(runs), root))
    if total:
        money = (f"; estimated cost {cost:.2f}" if priced
                 else "; no price known for every critic")
        print(f"critic queries of the runs to do: about {total}; the cache holds up to "
              f"{min(cached, total)} of them (answers of the same critics){money}")
    for part in parts:
        print(part.command(root if not part.name else root.parent))
    return 0
