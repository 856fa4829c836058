"""The object catalogue: colours, shapes, sizes and masses (docs/environment.md)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from lanro.env.modes import Mode


@dataclass(frozen=True)
class Colour:
    """A named object colour with its RGB value (0-255)."""

    name: str
    rgb: tuple[int, int, int]

    @property
    def rgba(self) -> tuple[float, float, float, float]:
        """The colour as an opaque RGBA tuple in [0, 1], as PyBullet expects."""
        return (self.rgb[0] / 255.0, self.rgb[1] / 255.0, self.rgb[2] / 255.0, 1.0)


BASE_COLOURS: tuple[Colour, ...] = (
    Colour("red", (255, 87, 89)),
    Colour("green", (89, 169, 79)),
    Colour("blue", (78, 121, 167)),
)
EXTRA_COLOURS: tuple[Colour, ...] = (
    Colour("yellow", (237, 201, 72)),
    Colour("purple", (176, 122, 161)),
    Colour("orange", (242, 142, 43)),
    Colour("magenta", (255, 157, 167)),
    Colour("cyan", (118, 183, 178)),
    Colour("brown", (156, 117, 95)),
)


class ShapeKind(StrEnum):
    """The PyBullet primitive a shape is built from."""

    BOX = "box"
    CYLINDER = "cylinder"


@dataclass(frozen=True)
class Shape:
    """An object shape: its word in instructions, its primitive, dimensions and mass.

    ``half_extents`` is used for boxes; ``radius`` and ``height`` for cylinders.
    """

    word: str
    kind: ShapeKind
    mass: float
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    height: float = 0.0

    @property
    def half_height(self) -> float:
        """Half the object's height: the z of its centre when it rests on the table top (z = 0)."""
        return self.half_extents[2] if self.kind is ShapeKind.BOX else self.height / 2.0


CUBE = Shape("square", ShapeKind.BOX, mass=2.0, half_extents=(0.02, 0.02, 0.02))
RECTANGLE = Shape("rectangle", ShapeKind.BOX, mass=2.0, half_extents=(0.04, 0.015, 0.015))
CYLINDER = Shape("cylinder", ShapeKind.CYLINDER, mass=6.0, radius=0.02, height=0.03)
ALL_SHAPES: tuple[Shape, ...] = (CUBE, RECTANGLE, CYLINDER)

LATERAL_FRICTION = 1.0
SPINNING_FRICTION = 0.005


@dataclass(frozen=True)
class ObjectSpec:
    """One catalogue entry: a coloured shape."""

    colour: Colour
    shape: Shape

    @property
    def name(self) -> str:
        """A readable name such as ``"red square"``."""
        return f"{self.colour.name} {self.shape.word}"


def mode_colours(mode: Mode) -> tuple[Colour, ...]:
    """The colours objects can take in ``mode``, in one-hot order."""
    return BASE_COLOURS + EXTRA_COLOURS if mode.varies_colour else BASE_COLOURS


def mode_shapes(mode: Mode) -> tuple[Shape, ...]:
    """The shapes objects can take in ``mode``, in one-hot order."""
    return ALL_SHAPES if mode.varies_shape else (CUBE,)


def catalogue(mode: Mode) -> tuple[ObjectSpec, ...]:
    """All objects of ``mode``: every colour with every shape (3, 9, 9 or 27 objects)."""
    return tuple(ObjectSpec(c, s) for s in mode_shapes(mode) for c in mode_colours(mode))
