"""The policy's value in the SAC actor loss: min (or, for an ensemble, mean) over critics of Q_i(s, a),
with every critic frozen.

The actor's path through the critics must give the action its gradient and the critics none (their
own loss trains them in the same backward pass), and must leave the critics' state parts, which the
data path reuses, as they are. Plain autograd through each critic's own layers, with their parameters
frozen for the call and the state parts detached, does exactly that, and in an interleaved A/B
(``benchmarks/kernels_ab.py``, docs/benchmarks.md) it was faster than a hand-written pass that sends
each row back through its minimising critic only.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Literal

import torch

from lanro.agent.networks import Critic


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


def policy_value(
    critics: list[Critic],
    state_parts: list[torch.Tensor],
    action: torch.Tensor,
    reduce: Literal["min", "mean"] = "min",
) -> torch.Tensor:
    """(B,) min (or mean) over ``critics`` of Q(s, ``action``) from their :meth:`Critic.state_part` of s.

    The critics are frozen: the gradient flows to ``action`` only (for the minimum, in each row through
    the critic that attains it, the first one on a tie, as ``torch.min``). The state parts are not
    modified.
    """
    with frozen(list(critics)):
        values = [
            critic.value_from(critic.hidden_from(part.detach(), action)[1])
            for critic, part in zip(critics, state_parts, strict=True)
        ]
    stacked = torch.stack(values)
    return stacked.mean(dim=0) if reduce == "mean" else stacked.min(dim=0).values
