"""Speed of the TDQN agent: one update, one action selection, and a whole training run.

    python benchmarks/agent_speed.py [--repeats 30] [--buffer 5000] [--pool 2000] [--steps 5000]

Whole run: a real ``vias train`` run of TDQN on Setup Table (environment steps, action
selection, replay and one update every ``update_every`` steps), in environment steps per
second; the reference's figure is estimated from its measured update and selection times
plus the same environment and replay costs.

Data: observations of 60-80 random tokens (vocabulary 300), 11 templates, 150 objects,
25 admissible actions per state, batch 64, prioritized replay. Two data sets:
  distinct  every observation different (worst case: no reuse at all);
  pooled    observations drawn from a pool of ``--pool`` texts, as a household task whose
            states recur (with the learner's target cache on).

Reference: the original TDQN encoder, four GRUs (``nn.GRU``, embedding 128, hidden 128) over
four strings, look / inventory / observation / previous action, whose lengths add up to the
single text's (about 60 / 10 / 20 / 10 %). It shares our heads, loss and target, so the ratio
measures the encoder. Also shown: our network with ``recurrence="native"`` (``nn.GRU``).
Times: median wall ms and, in brackets, median CPU ms of this process, on one thread;
ratios use CPU ms (robust to other processes on the machine).
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections.abc import Callable

import numpy as np
import torch
from torch import nn

from vias.agent import AgentConfig, PrioritizedReplay, TDQNLearner, Transition, torch_setup
from vias.agent.network import Heads, TDQNNetwork, head_values
from vias.agent.policy import score_actions, select_softmax

VOCAB, N_TEMPLATES, N_OBJECTS, N_ADMISSIBLE = 300, 11, 150, 25
ARITY = [1, 1, 2, 2, 1, 1, 1, 1, 0, 1, 1]  # walk, grab, put on, put in, open, close, ...


def random_obs(rng: np.random.Generator) -> np.ndarray:
    return rng.integers(2, VOCAB, size=int(rng.integers(60, 81)))


def random_admissible(rng: np.random.Generator) -> np.ndarray:
    u = rng.integers(0, N_TEMPLATES, size=N_ADMISSIBLE)
    arity = np.array(ARITY)[u]
    x = np.where(arity >= 1, rng.integers(1, N_OBJECTS, size=N_ADMISSIBLE), 0)
    y = np.where(arity >= 2, rng.integers(1, N_OBJECTS, size=N_ADMISSIBLE), 0)
    return np.stack([u, x, y], 1)


def fill_buffer(n: int, pool: int | None, seed: int) -> PrioritizedReplay:
    rng = np.random.default_rng(seed)
    states = [(random_obs(rng), random_admissible(rng)) for _ in range(pool or 0)]

    def state():
        return (
            states[int(rng.integers(pool))] if pool else (random_obs(rng), random_admissible(rng))
        )

    buffer = PrioritizedReplay(n)
    for _ in range(n):
        (o, adm), (o2, adm2) = state(), state()
        buffer.add(
            Transition(
                o,
                tuple(adm[0]),
                float(rng.random() < 0.05),
                o2,
                bool(rng.random() < 0.05),
                adm2,
                f=float(rng.random()),
            )
        )
    return buffer


class ReferenceTDQNNetwork(nn.Module):
    """The original TDQN encoder: one embedding, four GRUs, concatenated, MLP, three heads."""

    def __init__(self, vocab_size: int, embedding_dim: int = 128, hidden: int = 128):
        super().__init__()
        self.embedding = nn.Embedding(vocab_size, embedding_dim, padding_idx=0)
        self.encoders = nn.ModuleList(
            [nn.GRU(embedding_dim, hidden, batch_first=True) for _ in range(4)]
        )
        self.hidden = nn.Linear(4 * hidden, hidden)
        self.template_head = nn.Linear(hidden, N_TEMPLATES)
        self.arg0_head = nn.Linear(hidden, N_OBJECTS)
        self.arg1_head = nn.Linear(hidden, N_OBJECTS)

    def forward(self, parts: list[tuple[torch.Tensor, torch.Tensor]]) -> Heads:
        codes = []
        for gru, (tokens, lengths) in zip(self.encoders, parts, strict=True):
            out, _ = gru(self.embedding(tokens))
            codes.append(out[torch.arange(len(tokens)), lengths.clamp(min=1) - 1])
        z = torch.relu(self.hidden(torch.cat(codes, 1)))
        return Heads(self.template_head(z), self.arg0_head(z), self.arg1_head(z))


def split_four(
    tokens: torch.Tensor, lengths: torch.Tensor
) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Cut each text into look / inventory / observation / previous action (60/10/20/10 %)."""
    cuts = [0.0, 0.6, 0.7, 0.9, 1.0]
    parts = []
    for a, b in itertools.pairwise(cuts):
        start = (lengths.double() * a).long()
        part_len = ((lengths.double() * b).long() - start).clamp(min=1)
        width = int(part_len.max())
        idx = (start.unsqueeze(1) + torch.arange(width)).clamp(max=tokens.shape[1] - 1)
        part = tokens.gather(1, idx) * (torch.arange(width) < part_len.unsqueeze(1))
        parts.append((part, part_len))
    return parts


def reference_update(net, target, optimizer, batch, arity, gamma=0.9) -> None:
    from vias.agent import losses

    heads = net(split_four(batch.obs_tokens, batch.obs_lengths))
    head_q, mask = head_values(heads, batch.obs_index, batch.actions, arity)
    with torch.no_grad():
        next_heads = target(split_four(batch.next_tokens, batch.next_lengths))
        y = losses.td_targets(
            next_heads,
            batch.next_index[batch.next_row],
            batch.next_row,
            batch.next_actions,
            arity,
            batch.rewards,
            batch.terminated,
            gamma,
        )
    loss = (batch.weights * losses.td_loss(head_q, mask, y, 1.0)).mean()
    optimizer.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(net.parameters(), 5.0)
    optimizer.step()


def timed_together(fns: dict[str, Callable], repeats: int) -> dict[str, tuple[float, float]]:
    """Median wall ms and median CPU ms of each function, run interleaved so that machine load
    hits all alike. CPU time (this process only) is the figure to trust on a busy machine."""
    for fn in fns.values():
        fn()  # warm-up
    wall: dict[str, list[float]] = {name: [] for name in fns}
    cpu: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            w0, c0 = time.perf_counter(), time.process_time()
            fn()
            cpu[name].append(time.process_time() - c0)
            wall[name].append(time.perf_counter() - w0)
    return {k: (1000 * float(np.median(wall[k])), 1000 * float(np.median(cpu[k]))) for k in fns}


def cycle(items: list):
    """A function returning the items in turn."""
    it = itertools.cycle(items)
    return lambda: next(it)


def updater(learner: TDQNLearner, next_batch: Callable) -> Callable:
    return lambda: learner.update(next_batch())


def bench_updates(data: str, pool: int | None, args, arity: torch.Tensor) -> dict:
    """Each variant runs over the same fresh batches (none seen twice, so a target cache
    starts cold, as right after a target sync)."""
    buffer = fill_buffer(args.buffer, pool, seed=1)
    rng = np.random.default_rng(2)
    batches = [buffer.sample(64, rng) for _ in range(args.repeats + 1)]
    ref = ReferenceTDQNNetwork(VOCAB)
    ref_target = ReferenceTDQNNetwork(VOCAB).requires_grad_(False)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=1e-3)
    ref_batch = cycle(batches)
    fns = {
        "reference TDQN update (4 GRUs)": lambda: reference_update(
            ref, ref_target, ref_opt, ref_batch(), arity
        )
    }
    variants = [("native nn.GRU", "native", 0), ("packed GRU", "packed", 0)]
    if pool:
        variants.append(("packed GRU + target cache", "packed", 100_000))
    for label, recurrence, cache in variants:
        cfg = AgentConfig(target_cache_size=cache, target_sync_every=10**9)
        learner = TDQNLearner(cfg, VOCAB, N_TEMPLATES, N_OBJECTS, ARITY)
        learner.online.recurrence = learner.target.recurrence = recurrence
        fns[f"vias update, {label}"] = updater(learner, cycle(batches))
    fns["sample + collate (PER, batch 64)"] = lambda: buffer.sample(64, rng)
    return {f"[{data}] {k}": v for k, v in timed_together(fns, args.repeats).items()}


def bench_selection(args, arity: torch.Tensor) -> dict:
    """Score the 25 admissible actions of one state, then softmax-sample."""
    rng = np.random.default_rng(3)
    states = [(random_obs(rng), random_admissible(rng)) for _ in range(64)]
    net, ref = TDQNNetwork(VOCAB, N_TEMPLATES, N_OBJECTS), ReferenceTDQNNetwork(VOCAB)
    next_state = cycle(states)

    def ours():
        o, adm = next_state()
        return select_softmax(score_actions(net, [o], [adm], arity)[0], 1.0, rng)

    def reference():
        o, adm = next_state()
        with torch.no_grad():
            tokens = torch.as_tensor(o).unsqueeze(0)
            heads = ref(split_four(tokens, torch.tensor([len(o)])))
            acts = torch.as_tensor(adm)
            hq, mask = head_values(heads, torch.zeros(len(acts), dtype=torch.long), acts, arity)
            q = (hq.sum(1) / mask.sum(1)).numpy()
        return select_softmax(q, 1.0, rng)

    def eight():
        q = score_actions(net, [s[0] for s in states[:8]], [s[1] for s in states[:8]], arity)
        return [select_softmax(v, 1.0, rng) for v in q]

    out = timed_together(
        {
            "select one state: reference TDQN (4 GRUs)": reference,
            "select one state: vias": ours,
            "select 8 states in one pass, per state: vias": eight,
        },
        10 * args.repeats,
    )
    key = "select 8 states in one pass, per state: vias"
    out[key] = (out[key][0] / 8, out[key][1] / 8)
    return out


def bench_run(steps: int, reference_ms: dict[str, float]) -> list[tuple[str, float]]:
    """Environment steps per second of a whole TDQN run (updates included)."""
    import tempfile

    from vias.train.config import RunConfig
    from vias.train.loop import Trainer

    config = RunConfig(task="setup-table", method="tdqn", steps=steps, eval_every=steps,
                       eval_episodes=1, checkpoint_every=steps)
    with tempfile.TemporaryDirectory() as out:
        trainer = Trainer(config, out, quiet=True)
        start_cpu = time.process_time()
        trainer.run()
        cpu = time.process_time() - start_cpu
    updates = trainer.learner.n_updates
    ours = steps / cpu
    # the reference does the same per step, with its own selection and update times
    ours_model_ms = (reference_ms["ours_select"] * steps + reference_ms["ours_update"] * updates)
    other_ms = max(cpu * 1000 - ours_model_ms, 0.0)
    reference_total_ms = (other_ms + reference_ms["ref_select"] * steps
                          + reference_ms["ref_update"] * updates)
    return [(f"whole run, vias ({steps} steps, {updates} updates)", ours),
            ("whole run, reference TDQN (estimated)", steps / (reference_total_ms / 1000))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--buffer", type=int, default=5000)
    parser.add_argument("--pool", type=int, default=2000)
    parser.add_argument("--steps", type=int, default=5000, help="steps of the whole-run figure")
    args = parser.parse_args()
    torch_setup(1)
    torch.manual_seed(0)
    arity = torch.tensor(ARITY)
    results = {}
    results.update(bench_updates("distinct", None, args, arity))
    results.update(bench_updates("pooled", args.pool, args, arity))
    results.update(bench_selection(args, arity))
    print(
        f"torch {torch.__version__}, {torch.get_num_threads()} thread(s); "
        "median wall ms [median CPU ms]; ratio = reference CPU ms / CPU ms"
    )
    base = None
    for name, (wall, cpu) in results.items():
        if "reference" in name:
            base = cpu
        compared = base and "reference" not in name and ("update" in name or "select" in name)
        ratio = f"  x{base / cpu:5.2f}" if compared else ""
        print(f"{name:<56} {wall:8.2f} [{cpu:7.2f}]{ratio}")
    cpu_of = {name: cpu for name, (_, cpu) in results.items()}
    component_ms = {
        "ours_update": cpu_of["[distinct] vias update, packed GRU"],
        "ref_update": cpu_of["[distinct] reference TDQN update (4 GRUs)"],
        "ours_select": cpu_of["select one state: vias"],
        "ref_select": cpu_of["select one state: reference TDQN (4 GRUs)"],
    }
    run = bench_run(args.steps, component_ms)
    print("environment steps per second (CPU time), updates included:")
    for name, rate in run:
        print(f"{name:<56} {rate:8.1f} steps/s")
    print(f"{'ratio vias / reference':<56} x{run[0][1] / run[1][1]:.2f}")


if __name__ == "__main__":
    main()
