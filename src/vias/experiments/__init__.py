"""Experiments: sweeps of task x method x critic x seed, their analysis and report, the paper's
reproduction, and the learned policy outside training (HTTP serving, program export).

- ``grid``: sweep specs (flags, TOML or YAML files), their expansion into runs and folders.
- ``sweep``: running a grid on a local process pool or on Ray, skipping finished runs.
- ``analysis``: learning curves over seeds, bootstrap bands, sample-efficiency figures.
- ``report``: Figure 2, Table 2 (with the paper's numbers), tables, Markdown and HTML.
- ``reproduce``: the quick and the full reproduction of the paper's Figure 2.
- ``estimate``: what a grid will cost before it runs (CPU hours, critic queries).
- ``policy`` and ``serve``: a run's greedy policy for given text, over HTTP, as programs.

Shipped sweep configs (the committed grids, ablations) live in ``configs/`` (``vias sweep
--list-configs``).
"""

from vias.experiments.grid import (
    RunSpec,
    SweepError,
    SweepSpec,
    expand_parts,
    load_sweep_file,
    load_sweep_parts,
)
from vias.experiments.sweep import SweepSummary, run_sweep

__all__ = ["RunSpec", "SweepError", "SweepSpec", "SweepSummary", "expand_parts",
           "load_sweep_file", "load_sweep_parts", "run_sweep"]
