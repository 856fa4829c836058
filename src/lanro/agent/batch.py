"""A batch of transitions for one SAC update, independent of where it came from."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass(frozen=True)
class Batch:
    """Raw (unnormalised) observations; ``terminated`` is a true end of the task (never the time limit)."""

    state: torch.Tensor  # (B, D) float32
    instruction: torch.Tensor  # (B, L) int64
    action: torch.Tensor  # (B, A) float32
    reward: torch.Tensor  # (B,) float32
    next_state: torch.Tensor  # (B, D) float32
    terminated: torch.Tensor  # (B,) float32, 1.0 where the episode truly ended
    # (B,) float32 gamma^m of an m-step return (``reward`` then sums m discounted rewards and
    # ``next_state`` is m steps on); None: one-step transitions, bootstrapped with gamma
    discount: torch.Tensor | None = None
    # (B,) float32, 1.0 where behaviour cloning imitates the action (None: every transition)
    cloned: torch.Tensor | None = None

    @classmethod
    def from_numpy(
        cls,
        state: np.ndarray,
        instruction: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        next_state: np.ndarray,
        terminated: np.ndarray,
        discount: np.ndarray | None = None,
        cloned: np.ndarray | None = None,
    ) -> Batch:
        """Wrap numpy arrays (no copy where dtypes already match)."""
        return cls(
            state=torch.from_numpy(np.ascontiguousarray(state, dtype=np.float32)),
            instruction=torch.from_numpy(np.ascontiguousarray(instruction, dtype=np.int64)),
            action=torch.from_numpy(np.ascontiguousarray(action, dtype=np.float32)),
            reward=torch.from_numpy(np.ascontiguousarray(reward, dtype=np.float32)),
            next_state=torch.from_numpy(np.ascontiguousarray(next_state, dtype=np.float32)),
            terminated=torch.from_numpy(np.ascontiguousarray(terminated, dtype=np.float32)),
            discount=None
            if discount is None
            else torch.from_numpy(np.ascontiguousarray(discount, dtype=np.float32)),
            cloned=None
            if cloned is None
            else torch.from_numpy(np.ascontiguousarray(cloned, dtype=np.float32)),
        )

    def to(self, device: torch.device) -> Batch:
        """The same batch on ``device`` (itself when it is there already)."""
        if self.state.device == device:
            return self
        return Batch(
            *(
                None if tensor is None else tensor.to(device, non_blocking=True)
                for tensor in (
                    self.state,
                    self.instruction,
                    self.action,
                    self.reward,
                    self.next_state,
                    self.terminated,
                    self.discount,
                    self.cloned,
                )
            )
        )

    def __len__(self) -> int:
        return self.state.shape[0]
