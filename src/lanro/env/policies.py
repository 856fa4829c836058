"""Scripted policies for data collection and tests: random, expert, wrong-object and noisy variants.

Every policy acts on the observation dict alone (it reads object positions and the instruction through
the mode's :class:`ObservationLayout` and :class:`Language`), so it works on any env instance, in worker
processes and on recorded states. Each owns a generator, re-seeded by ``reset(observation, seed)``.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lanro.env.language import Language
from lanro.env.layout import ObservationLayout
from lanro.env.objects import ALL_SHAPES
from lanro.env.robot import ACTION_SIZE, EE_STEP

Observation = dict[str, np.ndarray]
HOVER = 0.03  # metres above the top face while moving over to the object
PRESS = 0.005  # metres below the top face once above it
ABOVE_RADIUS = 0.015  # horizontal distance under which the end-effector counts as above the object
_HALF_HEIGHT = {shape.word: shape.half_height for shape in ALL_SHAPES}


def half_height(shape_word: str) -> float:
    """Half the height of the shape named ``shape_word``."""
    return _HALF_HEIGHT[shape_word]


class Policy(Protocol):
    """What the collector needs from a policy."""

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Start an episode from its first observation; ``seed`` re-seeds the policy's generator."""

    def act(self, observation: Observation) -> np.ndarray:
        """Return a float32 action in [-1, 1]^3."""


def goal_index(layout: ObservationLayout, language: Language, observation: Observation) -> int:
    """Index of the object the instruction names, read from the instruction tokens and the one-hots."""
    colour, shape = language.parse_object(language.decode(observation["instruction"]))
    return layout.find_object(observation["observation"], colour, shape)


def reach_target(layout: ObservationLayout, observation: Observation, index: int) -> np.ndarray:
    """Where the expert sends the end-effector to touch object ``index`` from above.

    Far from the object (horizontally), a point ``HOVER`` above its top face, so the closed fingers
    never sweep into its side; once above it, a point ``PRESS`` below its top face, so they touch it.
    """
    obs = observation["observation"]
    position = layout.object_position(obs, index).astype(np.float64)
    top = position[2] + half_height(layout.object_properties(obs, index)[1])
    horizontal = np.linalg.norm(position[:2] - layout.ee_position(obs)[:2])
    return np.array([position[0], position[1], top + (HOVER if horizontal > ABOVE_RADIUS else -PRESS)])


def reach_action(layout: ObservationLayout, observation: Observation, index: int) -> np.ndarray:
    """The proportional action towards :func:`reach_target`: clip((target - ee) / 0.04, -1, 1)."""
    delta = reach_target(layout, observation, index) - layout.ee_position(observation["observation"])
    return np.clip(delta / EE_STEP, -1.0, 1.0).astype(np.float32)


class RandomPolicy:
    """Uniform random actions."""

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Re-seed when a seed is given."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)

    def act(self, observation: Observation) -> np.ndarray:
        """A uniform action in [-1, 1]^3."""
        return self.rng.uniform(-1.0, 1.0, size=ACTION_SIZE).astype(np.float32)


class ExpertPolicy:
    """Moves the end-effector straight to the instructed object."""

    def __init__(self, layout: ObservationLayout, language: Language) -> None:
        self.layout, self.language = layout, language
        self.target = 0

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Find the goal object from the instruction."""
        self.target = goal_index(self.layout, self.language, observation)

    def act(self, observation: Observation) -> np.ndarray:
        """Proportional step towards the goal object."""
        return reach_action(self.layout, observation, self.target)


class WrongObjectPolicy:
    """Moves to an object the instruction does not name (a fixed ``index``, or a random one per episode)."""

    def __init__(
        self, layout: ObservationLayout, language: Language, index: int | None = None, seed: int | None = None
    ) -> None:
        if layout.num_objects < 2:
            raise ValueError("the wrong-object policy needs num_objects >= 2")
        self.layout, self.language, self.index = layout, language, index
        self.rng = np.random.default_rng(seed)
        self.target = 0

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Pick the wrong object for this episode."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        goal = goal_index(self.layout, self.language, observation)
        if self.index is not None:
            if self.index == goal:
                raise ValueError(f"object {self.index} is this episode's goal, not a wrong object")
            self.target = self.index
        else:
            others = [i for i in range(self.layout.num_objects) if i != goal]
            self.target = others[int(self.rng.integers(len(others)))]

    def act(self, observation: Observation) -> np.ndarray:
        """Proportional step towards the wrong object."""
        return reach_action(self.layout, observation, self.target)


class NoisyPolicy:
    """A base policy with Gaussian action noise and epsilon-random actions, on its own generator.

    With ``wrong_object_prob`` > 0 and a ``wrong`` policy, each episode follows ``wrong`` instead of
    ``base`` with that probability (the "aim at the wrong object" noise of docs/environment.md).
    """

    def __init__(
        self,
        base: Policy,
        noise_std: float = 0.1,
        epsilon: float = 0.0,
        wrong: Policy | None = None,
        wrong_object_prob: float = 0.0,
        seed: int | None = None,
    ) -> None:
        for name, value in (("epsilon", epsilon), ("wrong_object_prob", wrong_object_prob)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name}={value} is not a probability in [0, 1]")
        if noise_std < 0:
            raise ValueError(f"noise_std={noise_std} must be >= 0")
        if wrong_object_prob > 0 and wrong is None:
            raise ValueError("wrong_object_prob > 0 needs a wrong-object policy")
        self.base, self.wrong = base, wrong
        self.noise_std, self.epsilon, self.wrong_object_prob = noise_std, epsilon, wrong_object_prob
        self.rng = np.random.default_rng(seed)
        self.active: Policy = base

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Re-seed, choose this episode's policy and reset it."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        use_wrong = self.wrong is not None and self.rng.random() < self.wrong_object_prob
        self.active = self.wrong if use_wrong else self.base
        self.active.reset(observation, seed=int(self.rng.integers(2**63)))

    def act(self, observation: Observation) -> np.ndarray:
        """The active policy's action, randomised with probability epsilon, plus Gaussian noise."""
        if self.rng.random() < self.epsilon:
            return self.rng.uniform(-1.0, 1.0, size=ACTION_SIZE).astype(np.float32)
        action = self.active.act(observation) + self.rng.normal(0.0, self.noise_std, size=ACTION_SIZE)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


class MixturePolicy:
    """Each episode follows one of several policies, chosen uniformly from the episode's seed."""

    def __init__(self, policies: list[Policy], seed: int | None = None) -> None:
        if not policies:
            raise ValueError("a mixture needs at least one policy")
        self.policies = policies
        self.rng = np.random.default_rng(seed)
        self.active: Policy = policies[0]

    def reset(self, observation: Observation, seed: int | None = None) -> None:
        """Re-seed, draw this episode's policy and reset it."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.active = self.policies[int(self.rng.integers(len(self.policies)))]
        self.active.reset(observation, seed=int(self.rng.integers(2**63)))

    def act(self, observation: Observation) -> np.ndarray:
        """The chosen policy's action."""
        return self.active.act(observation)


def make_policy(
    name: str,
    layout: ObservationLayout,
    language: Language,
    noise_std: float = 0.1,
    epsilon: float = 0.05,
    wrong_object_prob: float = 0.25,
    seed: int | None = None,
) -> Policy:
    """Build a scripted policy by name: random, expert, wrong-object, noisy-expert or mixed.

    ``mixed`` draws one of the other four for each episode.
    """
    if name == "random":
        return RandomPolicy(seed)
    if name == "expert":
        return ExpertPolicy(layout, language)
    if name == "wrong-object":
        return WrongObjectPolicy(layout, language, seed=seed)
    if name == "noisy-expert":
        wrong = WrongObjectPolicy(layout, language) if layout.num_objects > 1 else None
        return NoisyPolicy(
            ExpertPolicy(layout, language),
            noise_std,
            epsilon,
            wrong,
            wrong_object_prob if wrong else 0.0,
            seed,
        )
    if name == "mixed":
        names = [n for n in POLICY_NAMES if n != "mixed" and (n != "wrong-object" or layout.num_objects > 1)]
        parts = [make_policy(n, layout, language, noise_std, epsilon, wrong_object_prob) for n in names]
        return MixturePolicy(parts, seed)
    raise ValueError(f"unknown policy {name!r}: choose one of {', '.join(POLICY_NAMES)}")


POLICY_NAMES = ("random", "expert", "wrong-object", "noisy-expert", "mixed")
