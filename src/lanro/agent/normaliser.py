"""Running mean/std observation normaliser (docs/training.md): raw clip ±200, std floor 0.01, clip ±20
after."""

from __future__ import annotations

import numpy as np
import torch

RAW_CLIP, STD_FLOOR, NORMALISED_CLIP = 200.0, 0.01, 20.0


class ObservationNormaliser:
    """Accumulates sums in float64; :meth:`normalise` works on torch tensors with the current statistics."""

    def __init__(self, size: int, device: torch.device | str = "cpu") -> None:
        self.size = size
        self.device = torch.device(device)
        self.count = 0
        self.total = np.zeros(size, dtype=np.float64)
        self.total_square = np.zeros(size, dtype=np.float64)
        self.mean = torch.zeros(size, device=self.device)
        self.std = torch.ones(size, device=self.device)

    def update(self, observations: np.ndarray) -> None:
        """Add (N, D) raw observations to the statistics."""
        clipped = np.clip(
            np.asarray(observations, dtype=np.float64).reshape(-1, self.size), -RAW_CLIP, RAW_CLIP
        )
        self.count += len(clipped)
        self.total += clipped.sum(axis=0)
        self.total_square += np.square(clipped).sum(axis=0)
        mean = self.total / max(self.count, 1)
        variance = np.maximum(self.total_square / max(self.count, 1) - mean**2, 0.0)
        self.mean = torch.as_tensor(mean, dtype=torch.float32, device=self.device)
        self.std = torch.as_tensor(
            np.maximum(np.sqrt(variance), STD_FLOOR), dtype=torch.float32, device=self.device
        )

    def normalise(self, observations: torch.Tensor) -> torch.Tensor:
        """Clip, standardise and clip again."""
        clipped = observations.clamp(-RAW_CLIP, RAW_CLIP)
        return ((clipped - self.mean) / self.std).clamp(-NORMALISED_CLIP, NORMALISED_CLIP)

    def state(self) -> dict[str, torch.Tensor]:
        """Tensors for a checkpoint."""
        return {
            "count": torch.tensor([self.count], dtype=torch.int64),
            "total": torch.as_tensor(self.total),
            "total_square": torch.as_tensor(self.total_square),
        }

    def load_state(self, state: dict[str, torch.Tensor]) -> None:
        """Restore from :meth:`state`."""
        self.count = 0
        self.total = np.zeros(self.size)
        self.total_square = np.zeros(self.size)
        count = int(state["count"][0])
        if count:
            self.count = count
            self.total = state["total"].cpu().numpy().astype(np.float64)
            self.total_square = state["total_square"].cpu().numpy().astype(np.float64)
            mean = self.total / count
            variance = np.maximum(self.total_square / count - mean**2, 0.0)
            self.mean = torch.as_tensor(mean, dtype=torch.float32, device=self.device)
            self.std = torch.as_tensor(
                np.maximum(np.sqrt(variance), STD_FLOOR), dtype=torch.float32, device=self.device
            )
