"""The policy's value in the SAC actor loss: min over critics of Q_i(s, a), with every critic frozen.

The minimum's gradient reaches, in each row, only the critic that attains it. Autograd would still run
the backward pass through every critic on every row (with zeros on the rows another critic won), so
:func:`policy_value` finds each row's minimising critic without a graph, and its backward pass runs each
critic's own action path (:meth:`Critic.hidden_from`, :meth:`Critic.value_from`, under autograd) on
the rows that critic won only: the same gradient (to the action only, as the critics are frozen) with
half the policy path's backward work for twin critics, and no copy of the critic's layers here.
:func:`policy_value_autograd` is the plain-autograd path the agent takes with ``Kernels.plain()``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

from lanro.agent.networks import Critic


class _PolicyValue(torch.autograd.Function):
    """min_i Q_i(s, action) from each critic's state part; differentiable in ``action`` only."""

    @staticmethod
    def forward(ctx, action: torch.Tensor, critics: list[Critic], *state_parts: torch.Tensor) -> torch.Tensor:
        """(B,) minimum over the critics; keeps each critic's state part on the rows it won."""
        values = torch.stack(
            [
                critic.value_from(critic.hidden_from(part, action)[1])
                for critic, part in zip(critics, state_parts, strict=True)
            ]
        )
        if len(critics) == 1:
            ctx.rows = [None]
            value = values[0]
            kept = [state_parts[0].clone()]  # the data path reuses the state part's memory
        else:
            value, winner = values.min(dim=0)
            ctx.rows = [torch.nonzero(winner == i).squeeze(1) for i in range(len(critics))]
            kept = [part.index_select(0, rows) for part, rows in zip(state_parts, ctx.rows, strict=True)]
        ctx.critics = critics
        ctx.save_for_backward(action, *kept)
        return value

    @staticmethod
    def backward(ctx, grad_value: torch.Tensor):
        """The action's gradient, each row through its minimising critic's own layers; none for the rest."""
        action, *state_parts = ctx.saved_tensors
        grad_action = torch.zeros_like(action)
        for critic, part, rows in zip(ctx.critics, state_parts, ctx.rows, strict=True):
            if rows is not None and not len(rows):
                continue
            chosen = action if rows is None else action.index_select(0, rows)
            upstream = grad_value if rows is None else grad_value.index_select(0, rows)
            with torch.enable_grad():  # ``part`` holds the rows this critic won
                chosen = chosen.detach().requires_grad_(True)
                value = critic.value_from(critic.hidden_from(part, chosen)[1])
                (grad_rows,) = torch.autograd.grad(value, chosen, upstream)
            if rows is None:
                grad_action = grad_rows
            else:
                grad_action.index_copy_(0, rows, grad_rows)
        return (grad_action, None, *([None] * len(state_parts)))


def policy_value(
    critics: list[Critic], state_parts: list[torch.Tensor], action: torch.Tensor
) -> torch.Tensor:
    """(B,) min over ``critics`` of Q(s, ``action``) from their :meth:`Critic.state_part` of s.

    The critics are frozen: the gradient flows to ``action`` only, each row through the critic that
    attains its minimum (the first one on a tie, as ``torch.min``). The state parts are not modified.
    """
    with torch.no_grad():
        parts = [part.detach() for part in state_parts]
    return _PolicyValue.apply(action, list(critics), *parts)


@contextmanager
def frozen(modules: list[Critic]) -> Iterator[None]:
    """The modules' parameters take no gradient inside the block (restored after)."""
    parameters = [p for module in modules for p in module.parameters() if p.requires_grad]
    for parameter in parameters:
        parameter.requires_grad_(False)
    try:
        yield
    finally:
        for parameter in parameters:
            parameter.requires_grad_(True)


def policy_value_autograd(
    critics: list[Critic], state_parts: list[torch.Tensor], action: torch.Tensor
) -> torch.Tensor:
    """:func:`policy_value` in plain autograd: every critic's backward on every row."""
    with frozen(list(critics)):
        values = [
            critic.value_from(critic.hidden_from(part.detach(), action)[1])
            for critic, part in zip(critics, state_parts, strict=True)
        ]
    return torch.stack(values).min(dim=0).values
