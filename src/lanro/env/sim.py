"""A thin wrapper around one PyBullet physics client (one per environment instance)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet_data

from lanro.env.quiet_import import import_quietly

pb = import_quietly("pybullet")

TIMESTEP = 1.0 / 500.0
SUBSTEPS = 20
GRAVITY = (0.0, 0.0, -9.81)


class Simulation:
    """Owns a PyBullet client and exposes the few calls the environment needs.

    Every call passes this client's id explicitly, so several simulations coexist in one process.
    DIRECT (headless) by default; ``gui=True`` opens a window for interactive use.
    """

    def __init__(self, gui: bool = False, timestep: float = TIMESTEP, substeps: int = SUBSTEPS) -> None:
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("PyBullet could not open a physics client")
        self.timestep = timestep
        self.substeps = substeps
        pb.setAdditionalSearchPath(pybullet_data.getDataPath(), physicsClientId=self.client)
        self.configure()

    def configure(self) -> None:
        """Apply the world settings (gravity, timestep, deterministic pair ordering)."""
        pb.setGravity(*GRAVITY, physicsClientId=self.client)
        pb.setTimeStep(self.timestep, physicsClientId=self.client)
        pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=self.client)

    def step(self) -> None:
        """Advance the world by one environment step (``substeps`` physics steps)."""
        client = self.client
        for _ in range(self.substeps):
            pb.stepSimulation(physicsClientId=client)

    def close(self) -> None:
        """Disconnect the client and free its memory; safe to call twice."""
        if self.client >= 0:
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
            self.client = -1

    # --- bodies -------------------------------------------------------------------------------------

    def load_urdf(self, path: str, position: Sequence[float], fixed_base: bool) -> int:
        """Load a URDF from pybullet_data and return its body id."""
        return pb.loadURDF(
            path,
            basePosition=position,
            useFixedBase=fixed_base,
            flags=pb.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
            physicsClientId=self.client,
        )

    def box_shape(self, half_extents: Sequence[float]) -> int:
        """Create a box collision shape and return its id."""
        return pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half_extents, physicsClientId=self.client)

    def cylinder_shape(self, radius: float, height: float) -> int:
        """Create a cylinder collision shape (axis along z) and return its id."""
        return pb.createCollisionShape(
            pb.GEOM_CYLINDER, radius=radius, height=height, physicsClientId=self.client
        )

    def box_visual(self, half_extents: Sequence[float], rgba: Sequence[float]) -> int:
        """Create a coloured box visual shape and return its id."""
        return pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba, physicsClientId=self.client
        )

    def cylinder_visual(self, radius: float, height: float, rgba: Sequence[float]) -> int:
        """Create a coloured cylinder visual shape and return its id."""
        return pb.createVisualShape(
            pb.GEOM_CYLINDER, radius=radius, length=height, rgbaColor=rgba, physicsClientId=self.client
        )

    def create_body(self, collision: int, visual: int, mass: float, position: Sequence[float]) -> int:
        """Create a single rigid body from shape ids and return its body id.

        Single bodies use maximal coordinates (plain rigid bodies rather than one-link multibodies):
        for the static scene boxes the physics is bit-identical and cheaper; for the objects the
        solver has less work (27 % fewer instructions per env step, measured with callgrind).
        """
        return pb.createMultiBody(
            baseMass=mass,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=position,
            useMaximalCoordinates=1,
            physicsClientId=self.client,
        )

    def remove_body(self, body: int) -> None:
        """Remove a body from the world."""
        pb.removeBody(body, physicsClientId=self.client)

    def set_friction(self, body: int, lateral: float, spinning: float | None = None, link: int = -1) -> None:
        """Set a body's (or link's) lateral and optionally spinning friction."""
        kwargs = {"lateralFriction": lateral}
        if spinning is not None:
            kwargs["spinningFriction"] = spinning
        pb.changeDynamics(body, link, physicsClientId=self.client, **kwargs)

    # --- state --------------------------------------------------------------------------------------

    def save_state(self) -> int:
        """Snapshot the whole world (including contact caches) in memory and return its id."""
        return pb.saveState(physicsClientId=self.client)

    def restore_state(self, state: int) -> None:
        """Restore a snapshot taken with :meth:`save_state`."""
        pb.restoreState(stateId=state, physicsClientId=self.client)

    def base_pose(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(position, quaternion xyzw) of a body's base."""
        return pb.getBasePositionAndOrientation(body, physicsClientId=self.client)

    def base_velocity(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(linear, angular) velocity of a body's base."""
        return pb.getBaseVelocity(body, physicsClientId=self.client)

    def euler(self, quaternion: Sequence[float]) -> tuple[float, float, float]:
        """Euler angles (roll, pitch, yaw) of a quaternion."""
        return pb.getEulerFromQuaternion(quaternion, physicsClientId=self.client)

    def contacts(self, body: int) -> list[tuple]:
        """All contact points involving ``body`` found by the last physics step."""
        return pb.getContactPoints(bodyA=body, physicsClientId=self.client)

    def render(
        self, width: int, height: int, target: Sequence[float], distance: float, yaw: float, pitch: float
    ) -> np.ndarray:
        """Render an RGB image (H, W, 3) uint8 with the headless TinyRenderer."""
        view = pb.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target,
            distance=distance,
            yaw=yaw,
            pitch=pitch,
            roll=0.0,
            upAxisIndex=2,
            physicsClientId=self.client,
        )
        proj = pb.computeProjectionMatrixFOV(
            fov=60.0, aspect=width / height, nearVal=0.1, farVal=10.0, physicsClientId=self.client
        )
        _, _, rgba, _, _ = pb.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=self.client,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
