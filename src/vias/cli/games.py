"""`vias plan` on a text game: the game's walkthrough (and, on request, the shortest plan);
on another registered environment, the plan its oracle follows."""

from __future__ import annotations

import json

from vias.cli import UsageError


def plan_game(args) -> int:
    from vias.games import GameError, make_env
    from vias.games.tw.oracle import SearchBudgetExceeded, shortest_plan_length

    try:
        env = make_env(args.task, args.split)
        _, info = env.reset(options={"instance_seed": args.seed})
    except (GameError, ValueError) as error:
        raise UsageError(str(error)) from None
    walkthrough = info["instance"].get("walkthrough")
    if walkthrough is None:
        walkthrough = oracle_plan(env, info)
    shortest: int | str | None = None
    if args.shortest and not hasattr(env, "tracker"):
        shortest = "unknown (a search of TextWorld games only)"
    elif args.shortest:
        try:
            shortest = shortest_plan_length(env.tracker)
        except SearchBudgetExceeded as error:
            shortest = f"unknown ({error})"
    env.close()
    result = {
        "task": args.task,
        "seed": args.seed,
        "split": args.split,
        "game": info["instance"].get("path", args.task),
        "goal": info["goal"],
        "solvable": bool(walkthrough),
        "length": len(walkthrough),
        "plan": walkthrough,
        "shortest_length": shortest,
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"Task: {args.task} (instance {args.seed}, {args.split} split): {result['game']}")
    print(f"Goal: {result['goal']}")
    source = "TextWorld's walkthrough" if hasattr(env, "tracker") else "The oracle's plan"
    print(f"{source}, {len(walkthrough)} steps (a plan, not always the shortest):")
    for number, command in enumerate(walkthrough, 1):
        print(f"  {number:2d}. {command}")
    if args.shortest:
        print(f"Shortest plan: {shortest} steps")
    return 0 if walkthrough else 1


def oracle_plan(env, info) -> list[str]:
    """The actions the environment's oracle takes to the goal; [] when it finds none."""
    plan: list[str] = []
    for _ in range(int(info["max_steps"])):
        best = env.oracle_context().best_action_index()
        if best is None:
            return []
        plan.append(env.admissible_texts[best])
        _, _, terminated, truncated, info = env.step(plan[-1])
        if terminated or truncated:
            return plan if info["success"] else []
    return []
