"""The gymnasium environment: one simulation, one Panda, one task, composed per instance."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lanro.env.language import INSTRUCTION_LENGTH, Language
from lanro.env.modes import Mode
from lanro.env.reach import MAX_OBJECTS, NLReachTask
from lanro.env.robot import ACTION_SIZE, FINGER_LINKS, Panda
from lanro.env.scene import build_scene
from lanro.env.sim import Simulation

EPISODE_STEPS = 50
OBSERVATION_BOUND = 240.0  # metres / radians / metres per second: far beyond anything physical here
CAMERA = {"target": (-0.1, 0.0, 0.0), "distance": 1.0, "yaw": 50.0, "pitch": -35.0}


def _check_choice(name: str, value: Any, valid: tuple) -> None:
    if value not in valid:
        raise ValueError(f"{name}={value!r} is not valid: choose one of {', '.join(map(repr, valid))}")


class LanroEnv(gym.Env):
    """LANRO: a Panda that must touch the object named by a 4-word instruction (docs/environment.md).

    Observation: ``{"observation": float32 vector, "instruction": int64 tokens of length 4}``.
    Action: end-effector displacement in [-1, 1]^3 (4 cm per unit). Reward 0 on success, else -1.
    Episodes are truncated after ``max_episode_steps`` (50); success ends an episode only with
    ``terminate_on_success``. With ``hindsight_prob > 0`` a drawn fraction of episodes reports the
    expert's hindsight instruction in ``info`` on the first wrong-object contact. Every step's ``info``
    also names the wrong object touched (``wrong_object``, its index in observation order, -1 for none)
    and the objects whose instruction holds at that step (``achieved_objects``: touched while the objects
    moved less than 2.5 cm in total), which hindsight relabelling rewards exactly.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(
        self,
        mode: str | Mode = "default",
        num_objects: int = 2,
        hindsight_prob: float = 0.0,
        synonyms: bool = False,
        terminate_on_success: bool = False,
        max_episode_steps: int = EPISODE_STEPS,
        render_mode: str | None = None,
        render_width: int = 480,
        render_height: int = 480,
        gui: bool = False,
    ) -> None:
        self.mode = Mode.parse(mode)
        _check_choice("num_objects", num_objects, tuple(range(1, MAX_OBJECTS + 1)))
        if not isinstance(hindsight_prob, int | float) or not 0.0 <= hindsight_prob <= 1.0:
            raise ValueError(f"hindsight_prob={hindsight_prob!r} is not valid: use a probability in [0, 1]")
        if not isinstance(max_episode_steps, int) or max_episode_steps < 1:
            raise ValueError(f"max_episode_steps={max_episode_steps!r} is not valid: use a positive integer")
        _check_choice("render_mode", render_mode, (None, *self.metadata["render_modes"]))
        _check_choice("synonyms", synonyms, (False, True))
        _check_choice("terminate_on_success", terminate_on_success, (False, True))
        self.num_objects = num_objects
        self.hindsight_prob = float(hindsight_prob)
        self.terminate_on_success = terminate_on_success
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.render_size = (render_width, render_height)

        self.language = Language(self.mode, synonyms=synonyms)
        self.sim = Simulation(gui=gui)
        self.scene = build_scene(self.sim)
        self.robot = Panda(self.sim)
        self.task = NLReachTask(self.sim, self.mode, self.language, num_objects)
        self.layout = self.task.layout
        self._empty_world = self.sim.save_state()

        self.action_space = spaces.Box(-1.0, 1.0, shape=(ACTION_SIZE,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": spaces.Box(
                    -OBSERVATION_BOUND, OBSERVATION_BOUND, shape=(self.layout.size,), dtype=np.float32
                ),
                "instruction": spaces.MultiDiscrete(
                    np.full(INSTRUCTION_LENGTH, self.language.size), dtype=np.int64
                ),
            }
        )
        self._obs = np.zeros(self.layout.size, dtype=np.float32)
        self._instruction = np.zeros(INSTRUCTION_LENGTH, dtype=np.int64)
        self._positions = np.zeros((num_objects, 3))
        self._steps = 0
        self._hindsight_given = False

    # --- gymnasium API ------------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode; ``reset(seed=s)`` fully determines it, ``reset()`` continues the generator."""
        super().reset(seed=seed)
        self.task.clear()
        self.sim.restore_state(self._empty_world)
        self.robot.reset()
        self.task.reset(self.np_random, self.hindsight_prob)
        self._instruction = self.language.encode(self.task.episode.instruction)
        self._steps = 0
        self._hindsight_given = False
        obs = self._observe()
        return obs, {"is_success": False, "instruction": self.task.episode.instruction}

    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Apply one end-effector displacement, advance 20 physics substeps and judge the task."""
        if self.task.episode is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (ACTION_SIZE,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 3 finite numbers (dx, dy, dz), got {action!r}")
        self.robot.step_action(action)
        self.sim.step()
        obs = self._observe()
        touched = self.task.touched(self._finger_contacts())
        achieved = self.task.achieved(touched, self._positions)
        success = self.task.episode.goal_index in achieved
        wrong = None if success else self.task.wrong_object(touched)
        self._steps += 1
        info: dict[str, Any] = {
            "is_success": success,
            "wrong_object_contact": wrong is not None,
            "wrong_object": -1 if wrong is None else wrong,
            "achieved_objects": tuple(achieved),
        }
        if wrong is not None and self.task.episode.hindsight_armed and not self._hindsight_given:
            self._hindsight_given = True
            sentence = self.task.hindsight_sentence(wrong)
            info["hindsight_instruction"] = sentence
            info["hindsight_instruction_tokens"] = self.language.encode(sentence)
        terminated = success and self.terminate_on_success
        truncated = self._steps >= self.max_episode_steps
        return obs, 0.0 if success else -1.0, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 from PyBullet's headless TinyRenderer when render_mode='rgb_array'."""
        if self.render_mode != "rgb_array":
            gym.logger.warn("render() needs render_mode='rgb_array'; returning None")
            return None
        return self.render_frame()

    def render_frame(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        """Render the scene camera headless, whatever ``render_mode`` is (used by dataset collection)."""
        default_width, default_height = self.render_size
        return self.sim.render(width or default_width, height or default_height, **CAMERA)

    def close(self) -> None:
        """Free the physics client; the env cannot be used afterwards."""
        self.sim.close()

    # --- helpers ------------------------------------------------------------------------------------

    def _observe(self) -> dict[str, np.ndarray]:
        self.robot.observe(self._obs)
        self._positions = self.task.observe(self._obs)
        np.clip(self._obs, -OBSERVATION_BOUND, OBSERVATION_BOUND, out=self._obs)
        return {"observation": self._obs.copy(), "instruction": self._instruction.copy()}

    def _finger_contacts(self) -> set[int]:
        return {c[2] for c in self.sim.contacts(self.robot.body) if c[3] in FINGER_LINKS}

    @property
    def instruction(self) -> str:
        """The current episode's instruction sentence."""
        if self.task.episode is None:
            raise RuntimeError("call reset() first")
        return self.task.episode.instruction
