"""Helpers of the experiments tests: tiny sweeps, synthetic run folders, the benchmarks."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from vias.agent.config import AgentConfig
from vias.experiments.grid import AXES
from vias.train.config import RunConfig, ShapingConfig
from vias.train.folder import RunFolder

Tiny = Callable[..., RunConfig]  # the ``tiny`` fixture of tests/conftest.py
BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


def load_benchmark(name: str, monkeypatch: pytest.MonkeyPatch | None = None) -> ModuleType:
    """``benchmarks/<name>.py`` (``studies/<script>`` for a study) as a fresh module, as it runs
    as a script: with benchmarks/ and the script's own folder on sys.path while it loads (some
    import a script beside them or a maintained one above) and in sys.modules under the
    script's name (a dataclass looks its module up there). With ``monkeypatch`` both last until
    the test ends (for a script that imports its neighbours inside a function) and are undone
    then."""
    path = BENCHMARKS / f"{name}.py"
    module_name = path.stem
    folders = list(dict.fromkeys([str(BENCHMARKS), str(path.parent)]))
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    if monkeypatch is not None:
        for folder in folders:
            monkeypatch.syspath_prepend(folder)
        monkeypatch.setitem(sys.modules, module_name, module)
        spec.loader.exec_module(module)
        return module
    sys.modules[module_name] = module
    sys.path[:0] = folders
    try:
        spec.loader.exec_module(module)
    finally:
        for folder in folders:
            sys.path.remove(folder)
    return module


def tiny_overrides(tiny_config: Tiny, **extra: Any) -> dict[str, Any]:
    """The sweep overrides that turn default runs into ``tiny`` runs."""
    tiny, default = tiny_config(), RunConfig()
    overrides: dict[str, Any] = {}
    for section, cls in ((None, RunConfig), ("agent", AgentConfig), ("shaping", ShapingConfig)):
        mine = tiny if section is None else getattr(tiny, section)
        theirs = default if section is None else getattr(default, section)
        for f in dataclasses.fields(cls):
            if f.name in ("agent", "shaping") or f.name in AXES:
                continue
            if getattr(mine, f.name) != getattr(theirs, f.name):
                overrides[f.name] = getattr(mine, f.name)
    overrides.update(extra)
    return overrides


def fake_run(
    tiny_config: Tiny,
    folder: Path,
    curve: list[tuple[int, float]],
    finished: bool = True,
    critic_stats: dict[str, Any] | None = None,
    **config: Any,
) -> RunConfig:
    """A run folder written by hand: config.json, metrics.csv, result.json (if finished)."""
    run_config = tiny_config(**config)
    run = RunFolder(folder)
    run.prepare(run_config)
    rows = [{"step": s, "success_rate": v, "mean_return": v, "mean_length": 5.0,
             "episodes": 3} for s, v in curve]
    if critic_stats:
        rows[-1].update({f"critic_{k}": v for k, v in critic_stats.items()})
    run.write_metrics(rows)
    if finished:
        run.write_json(run.result_path, {"steps": curve[-1][0], "final": rows[-1],
                                         "critic": None, "vis": None, "wall_time": 1.0})
    return run_config
