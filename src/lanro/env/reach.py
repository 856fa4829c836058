"""The NLReach task: touch the object named by the instruction without displacing the others."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lanro.env.language import Language
from lanro.env.layout import OBJECT_DYNAMIC_SIZE, ObservationLayout
from lanro.env.modes import Mode
from lanro.env.objects import (
    LATERAL_FRICTION,
    SPINNING_FRICTION,
    ObjectSpec,
    ShapeKind,
    catalogue,
    mode_colours,
    mode_shapes,
)
from lanro.env.sim import Simulation

SPAWN_RANGE = 0.15
MIN_OBJECT_DISTANCE = 0.12
SUCCESS_DISPLACEMENT = 0.025
MAX_OBJECTS = 4


@dataclass(frozen=True)
class Episode:
    """What a reset drew: the objects (in observation order), the goal and the sentences."""

    objects: tuple[ObjectSpec, ...]
    goal_index: int
    instruction: str
    hindsight_armed: bool
    hindsight_verb_index: int


class NLReachTask:
    """Draws objects and an instruction each episode, writes the object observations, judges success.

    The task owns the object bodies; the robot is reached only through the contacts handed to
    :meth:`evaluate`, so the task never depends on the robot class.
    """

    def __init__(self, sim: Simulation, mode: Mode, language: Language, num_objects: int) -> None:
        self.sim = sim
        self.mode = mode
        self.language = language
        self.num_objects = num_objects
        self.layout = ObservationLayout(mode, num_objects)
        self.catalogue = catalogue(mode)
        self._colour_index = {c.name: i for i, c in enumerate(mode_colours(mode))}
        self._shape_index = {s.word: i for i, s in enumerate(mode_shapes(mode))}
        self._collision = {s.word: self._collision_shape(s) for s in mode_shapes(mode)}
        self._visual: dict[str, int] = {}
        self.bodies: list[int] = []
        self.episode: Episode | None = None
        self.initial_positions = np.zeros((num_objects, 3))
        self._object_size = self.layout.object_size
        self._offsets = [self.layout.object_offset(i) for i in range(num_objects)]
        self._static = np.zeros((num_objects, self._object_size - OBJECT_DYNAMIC_SIZE), dtype=np.float32)
        self._positions = np.zeros((num_objects, 3))

    def _collision_shape(self, shape) -> int:
        if shape.kind is ShapeKind.BOX:
            return self.sim.box_shape(shape.half_extents)
        return self.sim.cylinder_shape(shape.radius, shape.height)

    def _visual_shape(self, spec: ObjectSpec) -> int:
        if spec.name not in self._visual:
            s, rgba = spec.shape, spec.colour.rgba
            self._visual[spec.name] = (
                self.sim.box_visual(s.half_extents, rgba)
                if s.kind is ShapeKind.BOX
                else self.sim.cylinder_visual(s.radius, s.height, rgba)
            )
        return self._visual[spec.name]

    def clear(self) -> None:
        """Remove the current episode's object bodies from the world."""
        for body in reversed(self.bodies):
            self.sim.remove_body(body)
        self.bodies = []

    def sample_episode(self, rng: np.random.Generator, hindsight_prob: float) -> tuple[Episode, np.ndarray]:
        """Draw objects, goal, instruction, expert gating and positions from ``rng`` (nothing is built).

        The draws are the same whatever ``hindsight_prob`` is, so a seed gives the same scene with and
        without the expert signal.
        """
        chosen = rng.choice(len(self.catalogue), size=self.num_objects, replace=False)
        objects = tuple(self.catalogue[int(i)] for i in chosen)
        goal_index = int(rng.integers(self.num_objects))
        sentences = self.language.sentences(objects[goal_index])
        instruction = sentences[int(rng.integers(len(sentences)))]
        armed = float(rng.random()) < hindsight_prob
        verb_index = int(rng.integers(len(self.language.sentences(objects[0]))))
        while True:
            xy = rng.uniform(-SPAWN_RANGE, SPAWN_RANGE, size=(self.num_objects, 2))
            gaps = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
            if (
                self.num_objects == 1
                or gaps[np.triu_indices(self.num_objects, 1)].min() > MIN_OBJECT_DISTANCE
            ):
                break
        positions = np.column_stack([xy, [o.shape.half_height for o in objects]])
        return Episode(objects, goal_index, instruction, armed, verb_index), positions

    def reset(self, rng: np.random.Generator, hindsight_prob: float) -> None:
        """Start an episode: draw it from ``rng`` and build its objects resting on the table."""
        episode, positions = self.sample_episode(rng, hindsight_prob)
        self.episode = episode
        for spec, position in zip(episode.objects, positions, strict=True):
            body = self.sim.create_body(
                self._collision[spec.shape.word], self._visual_shape(spec), spec.shape.mass, position.tolist()
            )
            self.sim.set_friction(body, LATERAL_FRICTION, SPINNING_FRICTION)
            self.bodies.append(body)
        self.initial_positions = positions
        self._static[:] = 0.0
        n_colours = len(self._colour_index)
        for i, spec in enumerate(episode.objects):
            self._static[i, self._colour_index[spec.colour.name]] = 1.0
            if self.layout.shape_one_hot_size:
                self._static[i, n_colours + self._shape_index[spec.shape.word]] = 1.0

    def observe(self, out: np.ndarray) -> np.ndarray:
        """Write every object's block into ``out`` (the part after the robot) and return positions (n, 3)."""
        base_pose, base_velocity, euler = self.sim.base_pose, self.sim.base_velocity, self.sim.euler
        positions = self._positions
        for i, (body, start) in enumerate(zip(self.bodies, self._offsets, strict=True)):
            position, quaternion = base_pose(body)
            linear, angular = base_velocity(body)
            positions[i] = position
            out[start : start + 3] = position
            out[start + 3 : start + 6] = euler(quaternion)
            out[start + 6 : start + 9] = linear
            out[start + 9 : start + 12] = angular
            out[start + OBJECT_DYNAMIC_SIZE : start + self._object_size] = self._static[i]
        return positions.copy()

    def displacement(self, positions: np.ndarray) -> float:
        """L2 norm of the concatenated displacement of all objects from their initial positions."""
        delta = (positions - self.initial_positions).ravel()
        return float(np.sqrt(delta @ delta))

    def touched(self, finger_bodies: set[int]) -> list[int]:
        """Indices (observation order) of the objects a finger touches."""
        return [i for i, body in enumerate(self.bodies) if body in finger_bodies]

    def achieved(self, touched: list[int], positions: np.ndarray) -> list[int]:
        """Indices of the objects whose instruction holds now: a finger touches the object and the objects
        moved less than 2.5 cm in total (the goals a hindsight instruction could name at this step)."""
        return touched if self.displacement(positions) < SUCCESS_DISPLACEMENT else []

    def wrong_object(self, touched: list[int]) -> int | None:
        """The first non-goal object a finger touches, if any."""
        assert self.episode is not None
        for index in touched:
            if index != self.episode.goal_index:
                return index
        return None

    def hindsight_sentence(self, index: int) -> str:
        """What the expert says when object ``index`` was touched: one of its sentences (pre-drawn verb)."""
        assert self.episode is not None
        sentences = self.language.sentences(self.episode.objects[index])
        return sentences[self.episode.hindsight_verb_index % len(sentences)]
