"""Process-level torch settings, and the device the agent's tensors live on."""

from __future__ import annotations

import re

import torch

DEVICE_CHOICES = "cpu, cuda, cuda:N or auto"
_DEVICE = re.compile(r"cpu|auto|cuda(:\d+)?")


def check_device(name: str) -> None:
    """Raise ValueError unless ``name`` is a device the agent knows how to ask for."""
    if not isinstance(name, str) or not _DEVICE.fullmatch(name):
        raise ValueError(f"device = {name!r} is invalid: must be one of {DEVICE_CHOICES}")


def resolve_device(name: str) -> torch.device:
    """The torch device of ``name``: ``auto`` is the GPU when torch sees one, else the CPU.
    Asking for ``cuda`` where torch sees no GPU is an error that says what to do."""
    check_device(name)
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ValueError(
                f"device {name}: torch sees no CUDA GPU here (this torch build: "
                f"{torch.__version__}); use --device cpu, or --device auto to take a GPU "
                "only where there is one"
            )
        index = torch.device(name).index or 0
        if index >= torch.cuda.device_count():
            raise ValueError(f"device {name}: only {torch.cuda.device_count()} GPU(s) here")
    return torch.device(name)


def device_record(device: torch.device) -> dict[str, str]:
    """What a run records of the device it ran on: the resolved name, and on a GPU its name
    and the torch and CUDA versions (nothing for the CPU, whose runs stay as they were)."""
    if device.type != "cuda":
        return {}
    index = device.index if device.index is not None else torch.cuda.current_device()
    return {"device": f"cuda:{index}", "gpu": torch.cuda.get_device_name(index),
            "torch": torch.__version__, "cuda": str(torch.version.cuda)}


def describe_device(name: str) -> str:
    """One line that says which device ``name`` gives here and why (ValueError when it
    cannot run here): ``device: cuda:0 (NVIDIA H100, torch 2.5.1 CUDA 12.4)``."""
    device = resolve_device(name)
    if device.type == "cuda":
        record = device_record(device)
        return (f"device: {record['device']} ({record['gpu']}, torch {record['torch']} "
                f"CUDA {record['cuda']})")
    if name == "cpu":
        return "device: cpu (as asked; one torch thread per run)"
    return (f"device: cpu (torch {torch.__version__} sees no CUDA GPU; one torch thread per "
            "run)")


def torch_setup(num_threads: int = 1) -> None:
    """Use ``num_threads`` torch intra-op threads (default 1); call early in a process that trains.

    The agent's matrices are small: more threads than cores (several runs per machine, each
    with torch's default of one thread per core) make it many times slower, not faster.
    """
    if num_threads < 1:
        raise ValueError(f"num_threads must be >= 1, got {num_threads}")
    if torch.get_num_threads() != num_threads:
        torch.set_num_threads(num_threads)
