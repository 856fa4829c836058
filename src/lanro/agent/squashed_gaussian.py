"""The actor's tanh-squashed Gaussian sample and its log-probability, with a hand-written gradient.

The action has a few dimensions, so the dozen element-wise steps of the sample and its log-probability
cost autograd more in bookkeeping than in arithmetic. :func:`squashed_sample` computes them with no
graph and gives the reparameterised gradient in a handful of operations:

    u = mean + std * noise,  a = tanh(u),
    log p = sum(-noise^2 / 2 - log std) - |A| log(2 pi) / 2 - sum(log(1 - tanh(u)^2))

with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)) (numerically stable), whose derivative in u is
-2 tanh(u). So d a / d u = 1 - a^2, d log p / d u = 2 a, and u moves with mean (1) and with log std
(std * noise = u - mean), while log p also has the direct term -1 in log std.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

HALF_LOG_2PI = 0.5 * math.log(2 * math.pi)
LOG_2 = math.log(2.0)


class _SquashedSample(torch.autograd.Function):
    """tanh(mean + std * noise) and its log-probability, differentiable in mean and log-std."""

    @staticmethod
    def forward(ctx, mean: torch.Tensor, log_std: torch.Tensor, noise: torch.Tensor):
        """The action (B, A) and its log-probability (B,)."""
        shift = log_std.exp().mul_(noise)  # std * noise = u - mean
        raw = mean + shift
        action = torch.tanh(raw)
        # -log(1 - tanh(u)^2) = 2 (softplus(-2u) + u - log 2), per dimension
        correction = F.softplus(raw * -2.0).add_(raw).sub_(LOG_2).mul_(2.0)
        log_prob = correction.sub_(log_std).addcmul_(noise, noise, value=-0.5).sum(1)
        log_prob -= HALF_LOG_2PI * mean.shape[1]
        ctx.save_for_backward(action, shift)
        return action, log_prob

    @staticmethod
    def backward(ctx, grad_action: torch.Tensor | None, grad_log_prob: torch.Tensor | None):
        """Gradients in mean and log-std (none for the noise)."""
        action, shift = ctx.saved_tensors
        if grad_action is None:
            grad_raw = torch.zeros_like(action)
        else:
            grad_raw = grad_action - grad_action * action * action
        if grad_log_prob is None:
            return grad_raw, grad_raw * shift, None
        grad_log_prob = grad_log_prob.unsqueeze(1)
        grad_raw.addcmul_(grad_log_prob, action, value=2.0)
        return grad_raw, (grad_raw * shift).sub_(grad_log_prob), None


def squashed_sample(
    mean: torch.Tensor, log_std: torch.Tensor, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """tanh(mean + std * noise) in [-1, 1] and its log-probability (B,), reparameterised: the gradient
    reaches ``mean`` and ``log_std`` as autograd's would through the same formulas."""
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
    return _SquashedSample.apply(mean, log_std, noise)


def squashed_sample_autograd(
    mean: torch.Tensor, log_std: torch.Tensor, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`squashed_sample` in plain autograd: the same noise draw and formulas."""
    noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype, device=mean.device)
    raw = mean + log_std.exp() * noise
    correction = 2.0 * (F.softplus(-2.0 * raw) + raw - LOG_2)  # -log(1 - tanh(u)^2)
    log_prob = (correction - log_std - 0.5 * noise * noise).sum(1) - HALF_LOG_2PI * mean.shape[1]
    return torch.tanh(raw), log_prob
