"""The policy's value in the SAC actor loss: min over critics of Q_i(s, a), with every critic frozen.

The minimum's gradient reaches, in each row, only the critic that attains it. Autograd would still run
the backward pass through every critic on every row (with zeros on the rows another critic won), so
:func:`policy_value` keeps each critic's activations for its own rows only and backpropagates each row
through that critic alone: the same gradient (to the action only, as the critics are frozen) with half
the policy path's backward work for twin critics.
"""

from __future__ import annotations

import torch

from lanro.agent.networks import Critic

_relu_backward = torch.ops.aten.threshold_backward  # the gradient autograd gives ReLU: zero where out <= 0


class _PolicyValue(torch.autograd.Function):
    """min_i Q_i(s, action) from each critic's state part; differentiable in ``action`` only."""

    @staticmethod
    def forward(ctx, action: torch.Tensor, critics: list[Critic], *state_parts: torch.Tensor) -> torch.Tensor:
        """(B,) minimum over the critics; keeps each critic's activations on the rows it wins."""
        activations = [
            critic.hidden_from(part, action) for critic, part in zip(critics, state_parts, strict=True)
        ]
        values = [critic.value_from(hidden) for critic, (_, hidden) in zip(critics, activations, strict=True)]
        if len(critics) == 1:
            ctx.rows = [None]
            value, saved = values[0], list(activations[0])
        else:
            value, winner = torch.stack(values).min(dim=0)
            ctx.rows = [torch.nonzero(winner == i).squeeze(1) for i in range(len(critics))]
            saved = [
                tensor.index_select(0, rows)
                for rows, pair in zip(ctx.rows, activations, strict=True)
                for tensor in pair
            ]
        weights = [w.detach() for c in critics for w in (c.action.weight, c.head_action.weight, c.out.weight)]
        ctx.save_for_backward(*saved, *weights)
        ctx.action_shape = action.shape
        return value

    @staticmethod
    def backward(ctx, grad_value: torch.Tensor):
        """The action's gradient, each row through its minimising critic; none for the rest."""
        saved = ctx.saved_tensors
        count = len(ctx.rows)
        activations, weights = saved[: 2 * count], saved[2 * count :]
        grad_action = grad_value.new_empty(ctx.action_shape)
        for i, rows in enumerate(ctx.rows):
            features, hidden = activations[2 * i], activations[2 * i + 1]
            action_weight, head_weight, out_weight = weights[3 * i : 3 * i + 3]
            grad = grad_value if rows is None else grad_value.index_select(0, rows)
            grad_hidden = _relu_backward(grad[:, None] * out_weight, hidden, 0.0)
            grad_features = _relu_backward(grad_hidden @ head_weight, features, 0.0)
            grad_rows = grad_features @ action_weight
            if rows is None:
                grad_action = grad_rows
            else:
                grad_action.index_copy_(0, rows, grad_rows)
        return (grad_action, None, *([None] * count))


def policy_value(
    critics: list[Critic], state_parts: list[torch.Tensor], action: torch.Tensor
) -> torch.Tensor:
    """(B,) min over ``critics`` of Q(s, ``action``) from their :meth:`Critic.state_part` of s.

    The critics are frozen: the gradient flows to ``action`` only, each row through the critic that
    attains its minimum (the first one on a tie, as ``torch.min``). The state parts are not modified.
    """
    return _PolicyValue.apply(action, list(critics), *[part.detach() for part in state_parts])
