"""Whether a change is exact bit for bit: the same runs on this code and on a commit's, their
final checkpoints compared.

    python benchmarks/same_bits.py [--baseline 511ba10] [--run "vias train options"]...

Each ``--run`` (default: a 2,000-step TDQN run on Prepare Food, and a 1,500-step TDQN+VIAS run
on Setup Table with oracle:0.05 and a small VIS of two rounds) trains on both codes, each in a
fresh process with a fresh critic cache (``grid_speed.run_in_child``), the two codes at once.
Then everything in the two final checkpoints must be equal: the networks (online, target, the
policy's average), Adam's state, the target cache, the replay with its priorities, D_init,
the run's random generators, and every evaluation's metrics. Left out: what a clock measures
(``wall_time``, ``ms_per_query``, ``seconds``, every ``..._seconds``), the run's folder, and
the process-wide generators (Python's, numpy's and torch's global ones), which a run neither
seeds nor draws from. Prints the first difference of a run that parts; exit status 1 if any
does.

A change that reorders floating-point sums parts here (the pinned-metrics test allows 1e-6);
for such a change, ``learning_check.py`` tells whether learning is the same within seed noise.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch

from grid_speed import ROOT, export_commit, run_in_child

DEFAULT_RUNS = (
    "--task prepare-food --method tdqn --steps 2000 --eval-every 500 --eval-episodes 5",
    "--task setup-table --method tdqn-vias --critic oracle:0.05 --steps 1500 --eval-every 500 "
    "--eval-episodes 5 --vis-observations 300 --vis-updates 150 --vis-round-observations 100 "
    "--vis-rounds 2",
)
# what a clock measures (and any "..._seconds"), and where the run was written
LEFT_OUT = frozenset({"seconds", "wall_time", "ms_per_query", "out"})
# the process-wide generators, kept for a resume: a run neither seeds nor draws from them (its
# own generators, under "generators", are compared), so they hold each process's entropy
PROCESS_GENERATORS = ("python", "numpy_global", "torch")


def _left_out(key) -> bool:
    return key in LEFT_OUT or (isinstance(key, str) and key.endswith("_seconds"))


def first_difference(a, b, path: str = "checkpoint") -> str | None:
    """Where two checkpoint values first differ (None when equal bit for bit)."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys = {key for key in a if not _left_out(key)}
        if keys != {key for key in b if not _left_out(key)}:
            return f"{path}: keys {sorted(set(a) ^ set(b), key=str)} in one only"
        for key in sorted(keys, key=str):
            found = first_difference(a[key], b[key], f"{path}[{key!r}]")
            if found:
                return found
        return None
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        if len(a) != len(b):
            return f"{path}: {len(a)} against {len(b)} items"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = first_difference(x, y, f"{path}[{i}]")
            if found:
                return found
        return None
    if isinstance(a, torch.Tensor) and isinstance(b, torch.Tensor):
        same = a.shape == b.shape and a.dtype == b.dtype and torch.equal(a, b)
        if not same and a.is_floating_point() and a.shape == b.shape:
            same = bool(((a == b) | (a.isnan() & b.isnan())).all())
        return None if same else f"{path}: tensors differ"
    if isinstance(a, np.ndarray) and isinstance(b, np.ndarray):
        return None if np.array_equal(a, b, equal_nan=a.dtype.kind == "f") else (
            f"{path}: arrays differ")
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return None
    if hasattr(a, "__dict__") and type(a) is type(b) and not isinstance(a, type):
        return first_difference(vars(a), vars(b), f"{path}.")
    return None if a == b else f"{path}: {a!r} against {b!r}"


def compare(run_args: str, baseline_src: Path, folder: Path) -> str | None:
    train_args = shlex.split(run_args)
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(lambda code: run_in_child(code[0], folder / code[1], train_args),
                      ((ROOT / "src", "this"), (baseline_src, "base"))))
    checkpoints = [torch.load(folder / name / "run" / "checkpoint.pt", weights_only=False)
                   for name in ("this", "base")]
    for checkpoint in checkpoints:
        for name in PROCESS_GENERATORS:
            checkpoint["rng"].pop(name, None)
    return first_difference(*checkpoints)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="HEAD", help="the commit to compare with")
    parser.add_argument("--run", action="append", default=None, metavar="OPTIONS",
                        help="vias train options of one run (repeatable; default: two runs)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    parted = False
    with tempfile.TemporaryDirectory(prefix="vias-same-bits-") as folder:
        baseline_src = export_commit(args.baseline, Path(folder) / "code")
        for number, run_args in enumerate(args.run or DEFAULT_RUNS):
            where = compare(run_args, baseline_src, Path(folder) / f"run-{number}")
            parted = parted or where is not None
            print(f"{'same bits' if where is None else 'PARTS'}   {run_args}"
                  + ("" if where is None else f"\n   first difference: {where}"))
    sys.exit(1 if parted else 0)


if __name__ == "__main__":
    main()
