"""Whether a training run's memory fits the machine, checked before the run starts: a batch or a replay
buffer far larger than the memory there is would otherwise end minutes later in an allocator's traceback
(or, for the replay, whose pages are only touched as it fills, in the kernel's out-of-memory killer).

The estimates are upper bounds from measurements on this toolkit's networks (docs/reliability.md):
one offline update at batch 32,768 and 131,072 (2 critics, 1 hidden layer) peaked 1.06 and 2.28 GB
resident, 12.4 KB per sample of the batch.
"""

from __future__ import annotations

import os

import torch

from lanro.commands import UserError

# bytes one sample of a batch costs in an update, per network (the actor and each critic)
UPDATE_BYTES_PER_SAMPLE_AND_NETWORK = 4_500
# a replay slot: observation and next observation, action, reward, done, instruction tokens, flags
REPLAY_BYTES_PER_VALUE = 4


def available_bytes(device: torch.device | None = None) -> int | None:
    """Memory a run can still take on ``device``: the free memory of a CUDA device, else the machine's
    available memory (``MemAvailable``); ``None`` where it cannot be told."""
    if device is not None and device.type == "cuda":
        free, _ = torch.cuda.mem_get_info(device)
        return int(free)
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return None


def update_bytes(batch_size: int, critics: int, hidden_layers: int) -> int:
    """An upper estimate of the memory one update of ``batch_size`` samples takes."""
    depth = 1 + 0.5 * (hidden_layers - 1)
    return int(batch_size * UPDATE_BYTES_PER_SAMPLE_AND_NETWORK * (critics + 1) * depth)


def replay_bytes(capacity: int, observation_size: int, action_size: int, instruction_length: int) -> int:
    """The memory a full replay buffer of ``capacity`` transitions holds."""
    values = 2 * observation_size + action_size + 4 + 2 * instruction_length
    return capacity * values * REPLAY_BYTES_PER_VALUE


def check_fits(needed: int, what: str, fix: str, device: torch.device | None = None) -> None:
    """A usage error when ``needed`` bytes (for ``what``) exceed the memory available on ``device``."""
    available = available_bytes(device)
    if available is not None and needed > available:
        where = f"{device}" if device is not None and device.type == "cuda" else "this machine"
        raise UserError(
            f"{what} needs about {needed / 1e9:.1f} GB, more than the {available / 1e9:.1f} GB {where} "
            f"has available: {fix}",
            2,
        )
