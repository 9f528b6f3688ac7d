"""The device option: names checked, GPUs asked for only where torch sees one, CPU runs alike."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from vias.agent import AgentConfig
from vias.agent.runtime import resolve_device
from vias.cli import main


@pytest.mark.parametrize("name", ["gpu", "cuda:x", "", "CPU"])
def test_an_unknown_device_name_is_refused_naming_the_field(name):
    with pytest.raises(ValueError, match="device"):
        AgentConfig(device=name)


def test_auto_takes_the_gpu_only_where_torch_sees_one():
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert resolve_device("auto").type == expected
    assert resolve_device("cpu") == torch.device("cpu")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_asking_for_cuda_without_a_gpu_says_what_to_do(tmp_path, capsys):
    with pytest.raises(ValueError, match="--device cpu"):
        resolve_device("cuda")
    code = main(["train", "--task", "setup-table", "--steps", "10", "--device", "cuda",
                 "--out", str(tmp_path / "run")])
    assert code == 2
    assert "--device cpu" in capsys.readouterr().err
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_auto_on_this_machine_gives_the_metrics_of_its_device(tmp_path):
    """--device auto is --device cpu where there is no GPU: the same run, bit for bit."""
    if torch.cuda.is_available():
        pytest.skip("on a GPU machine auto picks the GPU")
    from vias.train.config import RunConfig
    from vias.train.folder import NONDETERMINISTIC_COLUMNS
    from vias.train.loop import train

    rows = {}
    for device in ("cpu", "auto"):
        config = RunConfig(task="setup-table", method="tdqn", steps=120, eval_every=60,
                           eval_episodes=2)
        config.agent.device = device
        config.agent.learning_starts = 40
        config.agent.batch_size = 8
        rows[device] = train(config, tmp_path / device, quiet=True).metrics
    def strip(metrics):
        return [{k: v for k, v in r.items() if k not in NONDETERMINISTIC_COLUMNS}
                for r in metrics]

    assert strip(rows["cpu"]) == strip(rows["auto"])
    assert np.isfinite([r["success_rate"] for r in rows["cpu"]]).all()


@pytest.fixture
def one_gpu(monkeypatch):
    """torch as it is on a machine with one NVIDIA H100 (nothing runs on it here)."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    monkeypatch.setattr(torch.cuda, "current_device", lambda: 0)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda index=0: f"NVIDIA H100 #{index}")
    monkeypatch.setattr(torch.version, "cuda", "12.4")


def test_the_device_line_says_what_was_chosen_and_why(one_gpu):
    from vias.agent.runtime import describe_device, device_record

    assert describe_device("auto") == (
        f"device: cuda:0 (NVIDIA H100 #0, torch {torch.__version__} CUDA 12.4)")
    assert describe_device("cuda:0").startswith("device: cuda:0 (NVIDIA H100 #0")
    assert device_record(torch.device("cuda")) == {
        "device": "cuda:0", "gpu": "NVIDIA H100 #0", "torch": torch.__version__,
        "cuda": "12.4"}
    assert device_record(torch.device("cpu")) == {}
    with pytest.raises(ValueError, match="only 1 GPU"):
        describe_device("cuda:1")


def test_without_a_gpu_auto_says_it_took_the_cpu(monkeypatch):
    from vias.agent.runtime import describe_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert describe_device("auto").startswith(
        f"device: cpu (torch {torch.__version__} sees no CUDA GPU")
    assert describe_device("cpu").startswith("device: cpu (as asked")


def test_sweep_prints_the_device_once(one_gpu, tmp_path, capsys):
    code = main(["sweep", "--tasks", "setup-table", "--methods", "tdqn", "--seeds", "0-2",
                 "--steps", "10", "--device", "auto", "--dry-run", "--out", str(tmp_path)])
    assert code == 0
    lines = [line for line in capsys.readouterr().out.splitlines()
             if line.startswith("device: ")]
    assert lines == [f"device: cuda:0 (NVIDIA H100 #0, torch {torch.__version__} CUDA 12.4)"]


def test_a_run_records_its_gpu_and_a_cpu_run_stays_as_it_was(tmp_path, monkeypatch, capsys):
    import json

    from vias.train import loop

    flags = ["train", "--task", "setup-table", "--steps", "20", "--eval-every", "20",
             "--eval-episodes", "1", "--learning-starts", "10", "--batch-size", "4", "--quiet"]
    assert main([*flags, "--out", str(tmp_path / "cpu")]) == 0
    assert "device" not in json.loads((tmp_path / "cpu" / "result.json").read_text())
    gpu = {"device": "cuda:0", "gpu": "NVIDIA H100", "torch": "2.5.1", "cuda": "12.4"}
    monkeypatch.setattr(loop, "device_record", lambda device: gpu)
    assert main([*flags, "--out", str(tmp_path / "gpu")]) == 0
    assert json.loads((tmp_path / "gpu" / "result.json").read_text())["device"] == gpu


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a GPU")
def test_train_with_auto_prints_the_cpu_it_took(tmp_path, capsys):
    code = main(["train", "--task", "setup-table", "--steps", "10", "--eval-every", "10",
                 "--eval-episodes", "1", "--device", "auto", "--out", str(tmp_path / "run")])
    assert code == 0
    printed = capsys.readouterr().out
    assert printed.count("device: cpu (torch") == 1 and "sees no CUDA GPU" in printed
