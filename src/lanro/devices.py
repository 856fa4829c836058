"""Which torch device a command computes on (``--device``): ``auto`` is CUDA when a CUDA GPU is
present, else the CPU. Results do not depend on it up to floating point: random draws come from CPU
generators on every device, and checkpoints are stored from the CPU, so they load on either."""

from __future__ import annotations

import argparse

import torch

DEVICE_HELP = "where torch computes: auto (CUDA when a GPU is present), cpu, cuda or cuda:N"


class DeviceError(ValueError):
    """A device that does not exist here."""


def resolve_device(name: str | torch.device = "auto") -> torch.device:
    """The device ``name`` stands for; ``DeviceError`` names the problem and the fix."""
    text = str(name).strip().lower()
    if text == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(text)
    except RuntimeError:
        raise DeviceError(f"{name!r} is not a device: use auto, cpu, cuda or cuda:N") from None
    if device.type == "cpu":
        return torch.device("cpu")
    if device.type != "cuda":
        raise DeviceError(f"{name}: only cpu and cuda are supported: use auto, cpu, cuda or cuda:N")
    if not torch.cuda.is_available():
        raise DeviceError(f"{name}: no CUDA GPU is available here: use cpu (or auto)")
    count = torch.cuda.device_count()
    if device.index is not None and device.index >= count:
        raise DeviceError(f"{name}: this machine has {count} CUDA device(s): use cuda:0 to cuda:{count - 1}")
    return device


def device_value(text: str) -> torch.device:
    """An argparse type for ``--device`` (a usage error names the problem and the fix)."""
    try:
        return resolve_device(text)
    except DeviceError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def add_device_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup, what: str = "") -> None:
    """Add ``--device`` (default ``auto``) to ``parser``; ``what`` says what runs on it."""
    help_text = DEVICE_HELP + (f"; {what}" if what else "")
    parser.add_argument("--device", type=device_value, default="auto", metavar="DEVICE", help=help_text)
