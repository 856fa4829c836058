"""What a collection is: every argument that decides the dataset's content, and the episode seeds."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from lanro.env.modes import Mode
from lanro.env.policies import POLICY_NAMES
from lanro.env.registration import paper_env_id

CHECKPOINT_POLICY = "checkpoint"


@dataclass(frozen=True)
class CollectConfig:
    """The content-defining arguments of ``lanro-collect`` (workers and paths are not among them)."""

    mode: str = "default"
    episodes: int = 100
    policy: str = "noisy-expert"
    seed: int = 0
    noise_std: float = 0.1
    epsilon: float = 0.05
    wrong_object_prob: float = 0.25
    hindsight_prob: float = 0.0
    num_objects: int = 2
    camera: str | None = None
    camera_height: int = 96
    camera_width: int = 96
    checkpoint: str | None = None  # a trained LCSAC policy (policy "checkpoint")
    checkpoint_fingerprint: str | None = None

    def __post_init__(self) -> None:
        Mode.parse(self.mode)
        if self.policy == CHECKPOINT_POLICY:
            if not self.checkpoint:
                raise ValueError(
                    "--policy checkpoint needs --checkpoint RUN (a lanro-train run or checkpoint)"
                )
        elif self.policy not in POLICY_NAMES:
            valid = ", ".join((*POLICY_NAMES, CHECKPOINT_POLICY))
            raise ValueError(f"unknown policy {self.policy!r}: choose one of {valid}")
        if self.episodes < 1:
            raise ValueError(f"episodes={self.episodes}: collect at least one episode")
        if not 0.0 <= self.hindsight_prob <= 1.0:
            raise ValueError(f"hindsight_prob={self.hindsight_prob} is not a probability in [0, 1]")
        if self.camera is not None and not self.camera.isidentifier():
            raise ValueError(f"camera name {self.camera!r} must be a plain identifier such as 'front'")

    @property
    def env_id(self) -> str:
        """The paper's id of the mode (``HI`` when the expert signal is recorded)."""
        return paper_env_id(Mode.parse(self.mode), hindsight=self.hindsight_prob > 0)

    def env_kwargs(self) -> dict:
        """Keyword arguments that build the collection env with ``LanroEnv(**kwargs)``."""
        return {
            "mode": Mode.parse(self.mode).value,
            "num_objects": self.num_objects,
            "hindsight_prob": self.hindsight_prob,
            "render_width": self.camera_width,
            "render_height": self.camera_height,
        }

    def policy_kwargs(self) -> dict:
        """Keyword arguments of the scripted policy (for a checkpoint: its fingerprint)."""
        if self.policy == CHECKPOINT_POLICY:
            return {"checkpoint_fingerprint": self.checkpoint_fingerprint}
        return {
            "noise_std": self.noise_std,
            "epsilon": self.epsilon,
            "wrong_object_prob": self.wrong_object_prob,
        }

    def to_dict(self) -> dict:
        """All fields, JSON-ready."""
        return asdict(self)

    @classmethod
    def from_dict(cls, payload: dict) -> CollectConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**payload)
