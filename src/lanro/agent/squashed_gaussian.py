"""The actor's tanh-squashed Gaussian sample and its log-probability, reparameterised:

    u = mean + std * noise,  a = tanh(u),
    log p = sum(-noise^2 / 2 - log std) - |A| log(2 pi) / 2 - sum(log(1 - tanh(u)^2))

with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) (numerically stable). Plain autograd: a
hand-written backward pass for these few element-wise steps was measured no faster in an interleaved
A/B (``benchmarks/kernels_ab.py``, docs/benchmarks.md) and was removed.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
LOG_2 = math.log(2.0)


def squashed_sample(
    mean: torch.Tensor, log_std: torch.Tensor, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """tanh(mean + std * noise) in [-1, 1] and its log-probability (B,), differentiable in ``mean``
    and ``log_std``. The noise comes from ``generator``'s device (the CPU for the agent's), then moves to
    ``mean``'s, so a run on a GPU draws the same noise as on the CPU."""
    where = generator.device if generator is not None else mean.device
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=where).to(mean.device)
    raw = mean + log_std.exp() * noise
    correction = 2.0 * (F.softplus(-2.0 * raw) + raw - LOG_2)  # -log(1 - tanh(u)^2)
    log_prob = (correction - log_std - 0.5 * noise * noise).sum(1) - HALF_LOG_2PI * mean.shape[1]
    return torch.tanh(raw), log_prob
