"""The Franka Emika Panda: loading, neutral pose, end-effector displacement control, proprioception."""

from __future__ import annotations

import numpy as np

from lanro.env.sim import Simulation, pb

URDF = "franka_panda/panda.urdf"
BASE_POSITION = (-0.6, 0.0, 0.0)
ARM_JOINTS = (0, 1, 2, 3, 4, 5, 6)
FINGER_JOINTS = (9, 10)
FINGER_LINKS = (9, 10)
TWO_PI = 2.0 * np.pi
EE_LINK = 11
NEUTRAL_ARM = (0.00, 0.41, 0.00, -1.85, 0.00, 2.26, 0.79)
NEUTRAL_FINGERS = (0.0, 0.0)
ARM_FORCES = (87.0, 87.0, 87.0, 87.0, 12.0, 60.0, 60.0)
FINGER_FORCES = (85.0, 85.0)
EE_STEP = 0.04  # metres of end-effector displacement per unit of action
DOWNWARD = (1.0, 0.0, 0.0, 0.0)  # quaternion (xyzw): gripper pointing at the table
IK_ITERATIONS = 100
IK_RESIDUAL = 1e-5
# Damped least squares with light joint damping converges to the 1e-5 m residual in a few iterations.
# PyBullet's null-space variant (rest poses) ignores the damping and stops 0.5 mm short after all 100
# iterations, at 12x the cost; every episode starts from the neutral pose instead (docs/environment.md).
IK_JOINT_DAMPING = 0.01
ROBOT_OBS_SIZE = 16
ACTION_SIZE = 3  # reach tasks: (dx, dy, dz), fingers held closed


class Panda:
    """A fixed-base Panda driven by end-effector displacements with its fingers held closed.

    ``step_action`` turns a 3-D action in [-1, 1] into a Cartesian target 4 cm per unit away from the
    current end-effector position, solves PyBullet's IK (downward orientation, neutral rest pose) and
    sets the joint motor targets. The physics step itself belongs to the simulation.
    """

    def __init__(self, sim: Simulation, base_position: tuple[float, float, float] = BASE_POSITION) -> None:
        self.sim = sim
        self.client = sim.client
        self.body = sim.load_urdf(URDF, base_position, fixed_base=True)
        self._controlled = list(ARM_JOINTS + FINGER_JOINTS)
        self._forces = list(ARM_FORCES + FINGER_FORCES)
        self._rest = list(NEUTRAL_ARM + NEUTRAL_FINGERS)
        self._damping = [IK_JOINT_DAMPING] * len(self._controlled)
        self.ee_position = np.zeros(3)

    def reset(self) -> None:
        """Put every joint at the neutral pose with zero velocity and hold it there."""
        for joint, angle in zip(self._controlled, self._rest, strict=True):
            pb.resetJointState(self.body, joint, angle, 0.0, physicsClientId=self.client)
        self.command_joints(self._rest)

    def inverse_kinematics(self, target: np.ndarray) -> list[float]:
        """Joint positions (arm and fingers) that put the end-effector at ``target``, pointing down."""
        return pb.calculateInverseKinematics(
            self.body,
            EE_LINK,
            targetPosition=target.tolist(),
            targetOrientation=DOWNWARD,
            jointDamping=self._damping,
            maxNumIterations=IK_ITERATIONS,
            residualThreshold=IK_RESIDUAL,
            physicsClientId=self.client,
        )

    def step_action(self, action: np.ndarray) -> None:
        """Command the joint targets that move the end-effector by ``EE_STEP * clip(action, -1, 1)``."""
        target = self.ee_position + EE_STEP * np.clip(action[:3], -1.0, 1.0)
        joints = list(self.inverse_kinematics(target))
        joints[7:9] = NEUTRAL_FINGERS
        self.command_joints(joints)

    def command_joints(self, joints: list[float]) -> None:
        """Set POSITION_CONTROL targets for the 7 arm joints and 2 fingers, with the Panda's motor forces."""
        pb.setJointMotorControlArray(
            self.body,
            self._controlled,
            pb.POSITION_CONTROL,
            targetPositions=joints,
            forces=self._forces,
            physicsClientId=self.client,
        )

    def observe(self, out: np.ndarray) -> None:
        """Write the 16 robot values into ``out``: EE position, EE linear velocity, EE Euler, arm joints.

        Also caches the EE position that the next action is relative to.
        """
        state = pb.getLinkState(
            self.body, EE_LINK, computeLinkVelocity=1, computeForwardKinematics=1, physicsClientId=self.client
        )
        joints = pb.getJointStates(self.body, ARM_JOINTS, physicsClientId=self.client)
        out[0:3] = state[0]
        out[3:6] = state[6]
        out[6:9] = pb.getEulerFromQuaternion(state[1], physicsClientId=self.client)
        # the downward gripper's roll sits on the +-pi wrap-around: taken in [0, 2 pi) it is continuous
        # where the arm works (observation version 2, docs/environment.md)
        out[6] %= TWO_PI
        out[9:16] = [j[0] for j in joints]
        self.ee_position = np.array(state[0])
