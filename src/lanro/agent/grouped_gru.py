"""A group of one-layer GRUs run side by side over the same short token sequences, with its own backward.

Every language encoder of an update (actor, critics, target critics) reads the same few distinct
instructions. The sequences are a handful of words, so autograd's cost is in the number of operations,
not their size: each GRU step is a dozen tiny tensors, and the autograd graph of the step costs more
than its arithmetic. :func:`grouped_gru` runs every step with no graph and backpropagates through time
by hand, with a few batched operations per step for the whole group. The equations are PyTorch's
``nn.GRU`` (gate order r, z, n):

    r, z = sigmoid(x W_ir + b_ir + h W_hr + b_hr), sigmoid(x W_iz + b_iz + h W_hz + b_hz)
    n = tanh(x W_in + b_in + r * (h W_hn + b_hn))
    h' = (1 - z) * n + z * h

The word inputs come from a table of ``V`` rows per GRU (the embedding, or the identity for one-hot
words), so the input projection is computed once per vocabulary word and gathered to the tokens.
"""

from __future__ import annotations

import torch

_tanh_backward = torch.ops.aten.tanh_backward  # grad * (1 - out^2), in one operation
_sigmoid_backward = torch.ops.aten.sigmoid_backward  # grad * out * (1 - out)


class _GroupedGru(torch.autograd.Function):
    """Final (or last-word) hidden states of G GRUs over (U, L) tokens; see :func:`grouped_gru`."""

    @staticmethod
    def forward(
        ctx,
        table: torch.Tensor,
        w_ih: torch.Tensor,
        w_hh: torch.Tensor,
        b_ih: torch.Tensor,
        b_hh: torch.Tensor,
        tokens: torch.Tensor,
        last: torch.Tensor | None,
    ) -> torch.Tensor:
        """(G, U, H) hidden states at each sequence's last word; keeps the gates for the backward."""
        count, rows, length = w_hh.shape[0], tokens.shape[0], tokens.shape[1]
        size = w_hh.shape[2]
        # the input projection of every vocabulary word, gathered to the tokens step by step
        projected = torch.baddbmm(b_ih.unsqueeze(1), table, w_ih.transpose(1, 2))  # (G, V, 3H)
        inputs = projected.index_select(1, tokens.t().reshape(-1)).view(count, length, rows, 3 * size)
        input_gates, input_candidates = (part.unbind(1) for part in inputs.split([2 * size, size], -1))
        w_hh_t, b_hh = w_hh.transpose(1, 2), b_hh.unsqueeze(1)
        hidden = inputs.new_zeros(count, rows, size)
        steps = []  # per step: h, sigmoid(r, z), r, z, n, h W_hn + b_hn, h - n
        outputs = []
        for x_gates, x_candidate in zip(input_gates, input_candidates, strict=True):
            recurrent_gates, recurrent_candidate = torch.baddbmm(b_hh, hidden, w_hh_t).split(
                [2 * size, size], -1
            )
            gates = torch.sigmoid(x_gates + recurrent_gates)
            reset, update = gates.chunk(2, -1)
            candidate = torch.tanh(torch.addcmul(x_candidate, reset, recurrent_candidate))
            difference = hidden - candidate
            steps.append((hidden, gates, reset, update, candidate, recurrent_candidate, difference))
            hidden = torch.addcmul(candidate, update, difference)
            outputs.append(hidden)
        ctx.steps = steps
        ctx.save_for_backward(table, w_ih, w_hh, tokens, last)
        if last is None:
            return hidden
        return torch.stack(outputs, 2)[:, torch.arange(rows, device=last.device), last]

    @staticmethod
    def backward(ctx, grad_output: torch.Tensor):
        """Backpropagation through time for the whole group at once."""
        table, w_ih, w_hh, tokens, last = ctx.saved_tensors
        steps, length = ctx.steps, len(ctx.steps)
        count, _, size = grad_output.shape
        if last is None:  # the output is the last step's hidden state
            grad_hidden, at_step = grad_output, None
        else:  # each row's output is its hidden state after its last word
            grad_hidden = torch.zeros_like(grad_output)
            at_step = (
                (last == torch.arange(length, device=last.device).unsqueeze(1))
                .to(grad_output.dtype)
                .unsqueeze(2)
                .unbind(0)
            )
        grad_recurrent, grad_inputs = [], []
        for step in reversed(range(length)):
            previous, gates, reset, update, candidate, recurrent_candidate, difference = steps[step]
            if at_step is not None:
                grad_hidden = torch.addcmul(grad_hidden, grad_output, at_step[step])
            through_update = grad_hidden * update
            grad_candidate = _tanh_backward(grad_hidden - through_update, candidate)
            grad_gates = _sigmoid_backward(
                torch.cat([grad_candidate * recurrent_candidate, grad_hidden * difference], -1), gates
            )
            grad_projection = torch.cat([grad_gates, grad_candidate * reset], -1)
            grad_recurrent.append(grad_projection)
            grad_inputs.append(torch.cat([grad_gates, grad_candidate], -1))
            grad_hidden = torch.baddbmm(through_update, grad_projection, w_hh)
        grad_recurrent = torch.cat(grad_recurrent[::-1], 1)  # (G, L U, 3H), time-major like the inputs
        previous = torch.cat([step[0] for step in steps], 1)
        grad_w_hh = torch.bmm(grad_recurrent.transpose(1, 2), previous)
        grad_b_hh = grad_recurrent.sum(1)
        grad_words = grad_recurrent.new_zeros(count, table.shape[1], 3 * size)
        grad_words.index_add_(1, tokens.t().reshape(-1), torch.cat(grad_inputs[::-1], 1))
        grad_w_ih = torch.bmm(grad_words.transpose(1, 2), table)
        grad_b_ih = grad_words.sum(1)
        grad_table = torch.bmm(grad_words, w_ih) if ctx.needs_input_grad[0] else None
        return grad_table, grad_w_ih, grad_w_hh, grad_b_ih, grad_b_hh, None, None


def grouped_gru(
    table: torch.Tensor,
    w_ih: torch.Tensor,
    w_hh: torch.Tensor,
    b_ih: torch.Tensor,
    b_hh: torch.Tensor,
    tokens: torch.Tensor,
    last: torch.Tensor | None = None,
) -> torch.Tensor:
    """Hidden states (G, U, H) of G GRUs, each over the same (U, L) ``tokens``.

    ``table`` (G, V, E) holds each GRU's word inputs (token ``t`` reads row ``t``); ``w_ih`` (G, 3H, E),
    ``w_hh`` (G, 3H, H), ``b_ih`` and ``b_hh`` (G, 3H) are the GRUs' stacked weights. The result is the
    hidden state after each sequence's word ``last`` (U,), or after the last token when ``last`` is
    None. Differentiable in the table and the weights; the gradient equals autograd's through
    ``nn.GRU``.
    """
    return _GroupedGru.apply(table, w_ih, w_hh, b_ih, b_hh, tokens, last)
