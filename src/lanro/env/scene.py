"""The static scene: floor plane, table and robot platform (docs/environment.md)."""

from __future__ import annotations

from dataclasses import dataclass

from lanro.env.sim import Simulation

PLANE = ((0.8, 0.8, 0.01), (-0.2, 0.0, -0.41))
TABLE = ((0.4, 0.4, 0.2), (-0.1, 0.0, -0.2))
PLATFORM = ((0.175, 0.175, 0.2), (-0.675, 0.0, -0.2))
TABLE_FRICTION = 1.0
GREY = (0.6, 0.6, 0.6, 1.0)
WOOD = (0.87, 0.8, 0.68, 1.0)


@dataclass(frozen=True)
class Scene:
    """Body ids of the static boxes."""

    plane: int
    table: int
    platform: int


def build_scene(sim: Simulation) -> Scene:
    """Create the three static boxes (mass 0) and return their ids; the table top is at z = 0."""
    bodies = []
    for (half, centre), rgba in ((PLANE, GREY), (TABLE, WOOD), (PLATFORM, GREY)):
        bodies.append(sim.create_body(sim.box_shape(half), sim.box_visual(half, rgba), 0.0, centre))
    scene = Scene(*bodies)
    sim.set_friction(scene.table, TABLE_FRICTION)
    return scene
