"""Critic speed: ms per query for minilm (cold and cached), llama.cpp, and cache hits.

    python benchmarks/critic_speed.py [--queries 200] [--llama-queries 5] [--no-llama]

Queries come from random walks in the vias household environment (all three tasks), or
from synthetic text when the environment is not importable. "cold" is a fresh critic
(model loaded beforehand, no embedding cached); "warm" asks the same queries again (all
embeddings in memory); "cache hit" is a CachedCritic answering from SQLite.

Against: the cache hit, what a rerun of the same queries pays, is the reference each cold and
warm figure is read beside; llama.cpp (a real language model served locally) beside minilm.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
import warnings
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
warnings.filterwarnings("ignore", module="gymnasium")


def env_queries(n: int, seed: int = 0):
    from vias.critics import CriticQuery

    try:
        import gymnasium as gym

        import vias.home  # noqa: F401 - registers the environments
    except Exception:  # the environment is optional here
        return synthetic_queries(n, seed)
    rng = random.Random(seed)
    queries = []
    tasks = ["vias/SetupTable-v0", "vias/PrepareFood-v0", "vias/TurnOnTV-v0"]
    episode = 0
    while len(queries) < n:
        env = gym.make(tasks[episode % 3], split="train")
        obs, info = env.reset(seed=seed + episode)
        episode += 1
        for _ in range(20):
            actions = tuple(info["admissible"])
            goal = obs.split("Obs:")[0].removeprefix("Goal:").strip().rstrip(".")
            queries.append(CriticQuery(goal, obs, actions))
            if len(queries) >= n:
                break
            obs, _, terminated, truncated, info = env.step(rng.choice(actions))
            if terminated or truncated:
                break
        env.close()
    return queries


def synthetic_queries(n: int, seed: int = 0):
    from vias.critics import CriticQuery

    rng = random.Random(seed)
    objects = ["plate", "wineglass", "apple", "cupcake", "remotecontrol", "book", "mug"]
    places = ["kitchentable", "kitchencounter", "sofa", "bookshelf", "fridge", "livingroom"]
    out = []
    for _ in range(n):
        o, p = rng.choice(objects), rng.choice(places)
        goal = f"put the {o} on the {p}"
        actions = tuple(
            rng.choice([f"grab the {x}", f"walk to the {y}", f"put the {x} on the {y}"]).format()
            for x, y in zip(rng.sample(objects, 5), rng.sample(places, 5), strict=True)
        )
        obs = f"Goal: {goal}. Obs: You are in the kitchen. You see a {p}. You hold nothing."
        out.append(CriticQuery(goal, obs, actions))
    return out


def per_query_ms(fn, queries, batch: int) -> float:
    start = time.perf_counter()
    for i in range(0, len(queries), batch):
        fn(queries[i : i + batch])
    return 1000.0 * (time.perf_counter() - start) / len(queries)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=200)
    parser.add_argument("--batch", type=int, default=1, help="queries per score() call")
    parser.add_argument("--llama-queries", type=int, default=5)
    parser.add_argument("--no-llama", action="store_true")
    args = parser.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    from vias.critics import CachedCritic, CriticCache
    from vias.critics.minilm import MiniLMCritic

    queries = env_queries(args.queries)
    n_actions = sum(len(q.actions) for q in queries) / len(queries)
    print(f"{len(queries)} queries, {n_actions:.1f} admissible actions per query on average")

    t0 = time.perf_counter()
    critic = MiniLMCritic()
    critic.check()
    print(f"minilm: model load {1000 * (time.perf_counter() - t0):.0f} ms")
    cold = per_query_ms(critic.score, queries, args.batch)
    warm = per_query_ms(critic.score, queries, args.batch)
    fresh = MiniLMCritic()
    fresh._encoder = critic.encoder  # same loaded model, empty embedding cache
    batched = per_query_ms(fresh.score, queries, 32)
    print(
        f"minilm: cold {cold:.2f} ms/query (batch {args.batch}), "
        f"cold {batched:.2f} ms/query (batch 32), warm {warm:.3f} ms/query"
    )

    with tempfile.TemporaryDirectory() as tmp:
        cached = CachedCritic(critic, CriticCache(Path(tmp) / "bench.sqlite"))
        fill = per_query_ms(cached.score, queries, args.batch)
        hit = per_query_ms(cached.score, queries, args.batch)
        hit32 = per_query_ms(cached.score, queries, 32)
        print(
            f"cache: miss+store {fill:.3f} ms/query, hit {hit:.3f} ms/query (batch "
            f"{args.batch}), hit {hit32:.3f} ms/query (batch 32)"
        )
        cached.cache.close()

    if args.no_llama:
        return 0
    try:
        from vias.critics.llamacpp import LlamaCppCritic

        t0 = time.perf_counter()
        llama = LlamaCppCritic(start=True)
    except Exception as error:
        print(f"llamacpp: not available ({error})")
        return 0
    print(
        f"llamacpp: server start {1000 * (time.perf_counter() - t0):.0f} ms "
        f"({llama.model}, mode {llama.mode})"
    )
    sample = queries[: args.llama_queries]
    ms = per_query_ms(llama.score, sample, 1)
    actions = sum(len(q.actions) for q in sample)
    print(
        f"llamacpp: {ms:.0f} ms/query, {ms * len(sample) / actions:.0f} ms/action "
        f"({len(sample)} queries, {actions} actions)"
    )
    llama.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
