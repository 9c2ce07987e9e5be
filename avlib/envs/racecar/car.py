"""The MIT racecar of ``pybullet_data`` with Racecar-Gym's actuators and an on-board RGB camera.

``racecar_differential.urdf`` is the model Racecar-Gym drives: Ackermann steering hinges and two mechanical
differentials that the gear constraints below close. It is used (rather than the simpler ``racecar.urdf``, whose four
wheels are driven independently) so that Racecar-Gym's actuator constants keep their meaning: the motor drives the
two differential rings (joints 8 and 15) with a 0.5 N m force limit, and the steering hinges (joints 0 and 2) are
position-controlled to at most 0.21 rad.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

URDF = os.path.join("racecar", "racecar_differential.urdf")
STEER_JOINTS = (0, 2)
MOTOR_JOINTS = (8, 15)
CAMERA_LINK = 5
REAR_WHEEL_LINKS = (12, 14)

MAX_STEER_RAD = 0.21
"""Racecar-Gym's steering range: target = -a x 0.42 x 0.5."""
MOTOR_VELOCITY = 100.0
"""Racecar-Gym's motor target (5.0 x 20 rad/s) for a >= 0; a < 0 targets 0 (brakes)."""
MOTOR_FORCE = 0.5
"""Racecar-Gym's motor force limit at |a| = 1."""
SPEED_TO_MOTOR = 25.0
"""Racecar-Gym's `speed` actuator: ring velocity target = speed (m/s) x 25."""

# (joint, joint, gear ratio, aux link): spider gears mesh with both side gears of each differential, and the front
# wheels turn with the front side gears relative to the front ring (aux link 15), which closes the drive train.
GEARS = ((9, 11, 1.0, -1), (10, 13, -1.0, -1), (9, 13, -1.0, -1),
         (16, 18, 1.0, -1), (16, 19, -1.0, -1), (17, 19, -1.0, -1),
         (1, 18, -1.0, 15), (3, 19, -1.0, 15))


def quat_yaw(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))


class Racecar:
    """One car inside one physics client.

    Args:
        client: a ``pybullet_utils.bullet_client.BulletClient``.
        x, y, yaw: start pose on the floor (metres, radians).
        speed: initial forward speed in m/s (the car starts rolling, so a given-speed task does not begin with a
            long acceleration).
    """

    def __init__(self, client: Any, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        import pybullet_data

        from avlib.envs.bullet import pybullet as p

        self.client = client
        self.body = client.loadURDF(os.path.join(pybullet_data.getDataPath(), URDF), [x, y, 0.05], quat_yaw(yaw))
        n = client.getNumJoints(self.body)
        self.links = list(range(-1, n))
        for j in range(n):
            client.setJointMotorControl2(self.body, j, p.VELOCITY_CONTROL, targetVelocity=0, force=0)
        for a, b, ratio, aux in GEARS:
            c = client.createConstraint(self.body, a, self.body, b, p.JOINT_GEAR, [0, 1, 0], [0, 0, 0], [0, 0, 0])
            client.changeConstraint(c, gearRatio=ratio, gearAuxLink=aux, maxForce=10000)
        for link in REAR_WHEEL_LINKS:
            # Racecar-Gym raises the rear tyres' grip from 0.5 to 0.8.
            client.changeDynamics(self.body, link, lateralFriction=0.8)
        self.place(x, y, yaw, speed)
        self._colors = {shape[1]: shape[7] for shape in client.getVisualShapeData(self.body)}
        self.visible = True

    def place(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Move the car to a pose on the floor, rolling forward at ``speed`` m/s."""
        self.client.resetBasePositionAndOrientation(self.body, [x, y, 0.05], quat_yaw(yaw))
        self.client.resetBaseVelocity(self.body, [speed * np.cos(yaw), speed * np.sin(yaw), 0.0], [0.0, 0.0, 0.0])

    def set_visible(self, visible: bool) -> None:
        """Show or hide the car's meshes (they cost 18-31 ms per rendered frame; the ego camera never needs them)."""
        if visible == self.visible:
            return
        for link, rgba in self._colors.items():
            self.client.changeVisualShape(self.body, link, rgbaColor=[*rgba[:3], rgba[3] if visible else 0.0])
        self.visible = visible

    def steer(self, a: float) -> None:
        """Racecar-Gym's steering actuator: hinge angle -a x 0.21 rad (a > 0 turns right)."""
        from avlib.envs.bullet import pybullet as p

        target = -float(np.clip(a, -1.0, 1.0)) * MAX_STEER_RAD
        self.client.setJointMotorControlArray(self.body, STEER_JOINTS, p.POSITION_CONTROL, targetPositions=[target, target])

    def motor(self, a: float) -> None:
        """Racecar-Gym's motor actuator: a >= 0 drives towards 100 rad/s, a < 0 brakes, force |a| x 0.5."""
        from avlib.envs.bullet import pybullet as p

        a = float(np.clip(a, -1.0, 1.0))
        target = MOTOR_VELOCITY if a >= 0 else 0.0
        self.client.setJointMotorControlArray(self.body, MOTOR_JOINTS, p.VELOCITY_CONTROL, targetVelocities=[target] * 2,
                                              forces=[abs(a) * MOTOR_FORCE] * 2)

    def speed_target(self, speed: float) -> None:
        """Racecar-Gym's speed actuator: ring velocity target speed x 25 at the full 0.5 force."""
        from avlib.envs.bullet import pybullet as p

        self.client.setJointMotorControlArray(self.body, MOTOR_JOINTS, p.VELOCITY_CONTROL,
                                              targetVelocities=[speed * SPEED_TO_MOTOR] * 2, forces=[MOTOR_FORCE] * 2)

    def pose(self) -> tuple[np.ndarray, float, float]:
        """Position (x, y), yaw and forward speed (m/s, negative when rolling backwards)."""
        pos, orn = self.client.getBasePositionAndOrientation(self.body)
        vel, _ = self.client.getBaseVelocity(self.body)
        x, y, z, w = orn
        yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        forward = vel[0] * np.cos(yaw) + vel[1] * np.sin(yaw)
        return np.array(pos[:2]), yaw, float(forward)

    def camera_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and 3x3 rotation of the camera link (x forward, z up)."""
        state = self.client.getLinkState(self.body, CAMERA_LINK)
        rot = np.array(self.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return np.array(state[4]), rot

    def touches(self, other: int) -> bool:
        """Whether the car has any contact point with body ``other``."""
        return len(self.client.getContactPoints(self.body, other)) > 0
