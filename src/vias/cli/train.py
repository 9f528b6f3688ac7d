"""`vias train`: one run; `vias play --checkpoint`: watch what it learned."""

from __future__ import annotations

import numpy as np

from vias.agent.runtime import describe_device
from vias.cli import UsageError
from vias.cli.options import add_dataclass_arguments, dataclass_from_args
from vias.train.config import RunConfig
from vias.train.folder import RunFolder


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "train",
        help="train one agent (task x method x critic x seed) into a run folder",
        description="Train on the task's train split, evaluating on the test instances of the "
        "--protocol (paper: the same home and distribution; heldout: held-out homes) at step "
        "0 and every --eval-every steps. Rerunning into the same --out resumes from "
        "the last checkpoint; a finished run does nothing.",
    )
    parser.add_argument("--out", required=True, help="run folder (created if missing)")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out with the config saved there",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--dry-run", action="store_true",
                        help="check the config and print the critic queries the run would make "
                        "(and their estimated cost), train nothing")
    add_dataclass_arguments(parser, RunConfig)
    parser.set_defaults(func=run)


def config_from_args(args) -> RunConfig:
    folder = RunFolder(args.out)
    base = None
    if args.resume:
        if not folder.config_path.is_file():
            raise UsageError(f"--resume: {args.out} holds no run (no config.json)")
        base = folder.saved_config()
    try:
        config = dataclass_from_args(RunConfig, args, base)
        config.validate()
        device_line = describe_device(config.agent.device)  # --device cuda without a GPU fails
    except (ValueError, TypeError) as error:
        raise UsageError(str(error)) from None
    if config.agent.device != "cpu" and not args.quiet:
        print(device_line, flush=True)
    return config


def run(args) -> int:
    from vias.cli.sweep import show_critic_options

    given = getattr(args, "critic_options", None)
    spec = getattr(args, "critic", None)
    if isinstance(given, list) and show_critic_options(
            [spec if isinstance(spec, str) else RunConfig().critic], given):
        return 0
    config = config_from_args(args)
    if args.dry_run:
        return dry_run(config, args.out)
    from vias.train.loop import train

    # bad files, critics, games and run folders raise errors that `vias.cli.main` prints
    # in one line
    result = train(config, args.out, quiet=args.quiet)
    final = result.metrics[-1] if result.metrics else {}
    if not args.quiet and final:
        print(
            f"{args.out}: step {final['step']}, success rate {float(final['success_rate']):.2f}"
            f", mean length {float(final['mean_length']):.1f}"
        )
    return 0


def dry_run(config: RunConfig, out: str) -> int:
    from vias.train.queries import estimate_queries

    critic = f", critic {config.critic}" if config.uses_critic else ""
    print(f"{config.method} on {config.task}{critic}, seed {config.seed}, {config.steps} steps "
          f"into {out}")
    print(estimate_queries(config).line())
    if config.uses_critic:
        for limit, name in ((config.critic_budget, "queries"),
                            (config.critic_cost_budget, "cost")):
            if limit is not None:
                print(f"critic budget: {limit:g} ({name}); past it f is unknown")
    return 0


def play_checkpoint(args) -> int:
    """An episode of a learned policy: its choices, the Q of the best alternatives, programs."""
    from vias.agent import Tokenizer
    from vias.games import GameError, make_env, task_title
    from vias.train.build import build_learner

    folder = RunFolder(args.checkpoint)
    if not folder.has_checkpoint:
        raise UsageError(f"{args.checkpoint} holds no checkpoint (run `vias train` first)")
    saved = folder.load_checkpoint()
    config = RunConfig.from_dict(saved["config"])
    if args.task and args.task != config.task:
        print(f"note: the policy was trained on {config.task}; playing {args.task}")
    task = args.task or config.task
    try:
        env = make_env(task, args.split, scene=args.scene, protocol=config.protocol,
                       home_seed=config.home_seed)
    except (GameError, ValueError) as error:
        raise UsageError(str(error)) from None
    tokenizer = Tokenizer.from_dict(saved["tokenizer"])
    learner = build_learner(config.agent, tokenizer, env)
    learner.load_state_dict(saved["learner"])
    observation, info = env.reset(options={"instance_seed": args.seed})
    print(
        f"Policy of {args.checkpoint} (step {saved['step']}), {task_title(task)}, "
        f"{args.split} instance {args.seed}; optimal length "
        f"{info['instance']['optimal_length']}"
    )
    print(observation)
    done = False
    while not done:
        q = learner.q_values([tokenizer.encode(observation)], [info["admissible_ids"]])[0]
        order = np.argsort(-q, kind="stable")
        chosen = int(order[0])
        alternatives = ", ".join(
            f"{info['admissible'][k]} ({q[k]:.3f})" for k in order[1 : 1 + args.top]
        )
        observation, _, terminated, truncated, info = env.step(info["admissible"][chosen])
        print(f"{info['steps']:3d}. {env.previous_action}  Q={q[chosen]:.3f}   "
              f"{info['program'] or ''}")
        print(f"     next best: {alternatives}")
        done = terminated or truncated
    print("success" if info["success"] else "failed", f"after {info['steps']} steps")
    return 0
