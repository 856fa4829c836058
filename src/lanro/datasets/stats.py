"""Feature statistics for meta/stats.json, in LeRobot's layout (min, max, mean, std, count, q01..q99).

Statistics are accumulated chunk by chunk so a writer never holds the whole dataset: moments are
exact (pooled), quantiles are the count-weighted mean of per-chunk quantiles, as LeRobot does.
"""

from __future__ import annotations

import numpy as np

QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


class RunningStats:
    """Statistics of one feature over frames added in chunks of shape (n, D) (images: (n, H, W, 3))."""

    def __init__(self, image: bool = False) -> None:
        self.image = image
        self.count = 0
        self._sum = self._sum_sq = self._min = self._max = None
        self._quantiles: dict[str, np.ndarray] = {}

    def add(self, values: np.ndarray) -> None:
        """Fold in a chunk of frames."""
        if len(values) == 0:
            return
        raw = values
        if self.image:  # per channel, scaled to [0, 1], shape (3, 1, 1) like LeRobot
            values = values.reshape(len(values), -1, 3).transpose(0, 2, 1).astype(np.float64) / 255.0
            flat = values.transpose(1, 0, 2).reshape(3, -1).T  # (pixels, 3)
            raw = flat
        else:
            values = values.reshape(len(values), -1)
            raw = values
            flat = values.astype(np.float64)
        n = len(values)
        chunk_sum, chunk_sq = flat.sum(axis=0), np.square(flat).sum(axis=0)
        chunk_min, chunk_max = raw.min(axis=0), raw.max(axis=0)
        chunk_q = np.quantile(flat, list(QUANTILES.values()), axis=0)
        if self.count == 0:
            self._sum, self._sum_sq, self._min, self._max = chunk_sum, chunk_sq, chunk_min, chunk_max
            self._quantiles = {k: chunk_q[i] * n for i, k in enumerate(QUANTILES)}
            self._pixels = len(flat)
        else:
            self._sum, self._sum_sq = self._sum + chunk_sum, self._sum_sq + chunk_sq
            self._min, self._max = np.minimum(self._min, chunk_min), np.maximum(self._max, chunk_max)
            for i, k in enumerate(QUANTILES):
                self._quantiles[k] = self._quantiles[k] + chunk_q[i] * n
            self._pixels += len(flat)
        self.count += n

    def result(self) -> dict[str, list]:
        """The JSON-ready statistics."""
        mean = self._sum / self._pixels
        std = np.sqrt(np.maximum(self._sum_sq / self._pixels - mean**2, 0.0))
        out = {
            "min": self._min,
            "max": self._max,
            "mean": mean,
            "std": std,
            "count": np.array([self.count]),
            **{k: q / self.count for k, q in self._quantiles.items()},
        }
        if self.image:
            out = {
                k: (v if k == "count" else np.asarray(v, dtype=np.float64).reshape(3, 1, 1))
                for k, v in out.items()
            }
        return {k: np.asarray(v).tolist() for k, v in out.items()}
