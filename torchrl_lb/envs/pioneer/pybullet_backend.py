"""PyBullet physics for the Pioneer task: the same scene as the MuJoCo backend, built from :class:`PioneerSpec`
with PyBullet primitives in a private (DIRECT) client."""

from __future__ import annotations

import numpy as np

from torchrl_lb.envs.pioneer.spec import PioneerSpec

__all__ = ["PybulletBackend"]


class PybulletBackend:
    """Places, steps and reads the Pioneer scene in PyBullet. Positions are planar: ``(x, y)``, yaw in radians."""

    def __init__(self, spec: PioneerSpec) -> None:
        import pybullet
        from pybullet_utils.bullet_client import BulletClient

        self.spec = spec
        self.p = p = BulletClient(connection_mode=pybullet.DIRECT)
        self._pb = pybullet
        p.setGravity(0, 0, -9.81)
        p.setTimeStep(spec.physics_dt)
        p.setPhysicsEngineParameter(numSubSteps=0, deterministicOverlappingPairs=1)
        floor = p.createMultiBody(0, p.createCollisionShape(pybullet.GEOM_PLANE))
        p.changeDynamics(floor, -1, lateralFriction=spec.friction)
        half, t, h = spec.arena_size / 2, spec.wall_thickness / 2, spec.wall_height / 2
        for x, y, sx, sy in [
            (half + t, 0, t, half + 2 * t),
            (-half - t, 0, t, half + 2 * t),
            (0, half + t, half + 2 * t, t),
            (0, -half - t, half + 2 * t, t),
        ]:
            shape = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[sx, sy, h])
            visual = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[sx, sy, h], rgbaColor=[0.6, 0.6, 0.6, 1])
            p.createMultiBody(0, shape, visual, basePosition=[x, y, h])
        self.car = self._build_car()
        c = spec.cube_size / 2
        cube_shape = p.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[c, c, c])
        cube_visual = p.createVisualShape(pybullet.GEOM_BOX, halfExtents=[c, c, c], rgbaColor=[0.1, 0.4, 0.9, 1])
        self.cube = p.createMultiBody(spec.cube_mass, cube_shape, cube_visual, basePosition=[2, 0, c])
        p.changeDynamics(self.cube, -1, lateralFriction=spec.friction, linearDamping=0.0, angularDamping=0.0)
        self._state = p.saveState()

    def _build_car(self) -> int:
        p, pb, spec = self.p, self._pb, self.spec
        lx, ly, lz = (s / 2 for s in spec.chassis_size)
        r = spec.wheel_radius
        chassis_pos = self._chassis_pos = [-spec.chassis_shift, 0, lz - r + 0.05]
        chassis = p.createCollisionShape(pb.GEOM_BOX, halfExtents=[lx, ly, lz], collisionFramePosition=chassis_pos)
        chassis_visual = p.createVisualShape(
            pb.GEOM_BOX, halfExtents=[lx, ly, lz], visualFramePosition=chassis_pos, rgbaColor=[0.8, 0.2, 0.1, 1]
        )
        along_y = pb.getQuaternionFromEuler([np.pi / 2, 0, 0])  # cylinders lie along y: the axle
        # Bullet's cylinder-plane contacts jump between rim edges (the car veers); a sphere of the wheel's
        # radius touches the floor right below the axle. The wheel keeps a cylinder's inertia (set below).
        wheel = p.createCollisionShape(pb.GEOM_SPHERE, radius=r)
        wheel_visual = p.createVisualShape(
            pb.GEOM_CYLINDER,
            radius=r,
            length=spec.wheel_width,
            visualFrameOrientation=along_y,
            rgbaColor=[0.1, 0.1, 0.1, 1],
        )
        caster = p.createCollisionShape(pb.GEOM_SPHERE, radius=spec.caster_radius)
        caster_z = spec.caster_radius - spec.wheel_height
        car = p.createMultiBody(
            baseMass=spec.chassis_mass,
            baseCollisionShapeIndex=chassis,
            baseVisualShapeIndex=chassis_visual,
            basePosition=[0, 0, spec.wheel_height],
            baseInertialFramePosition=chassis_pos,
            linkMasses=[spec.wheel_mass, spec.wheel_mass, spec.caster_mass],
            linkCollisionShapeIndices=[wheel, wheel, caster],
            linkVisualShapeIndices=[wheel_visual, wheel_visual, -1],
            linkPositions=[[0, spec.track / 2, 0], [0, -spec.track / 2, 0], [-spec.caster_offset, 0, caster_z]],
            linkOrientations=[[0, 0, 0, 1]] * 3,
            linkInertialFramePositions=[[0, 0, 0]] * 3,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 3,
            linkParentIndices=[0, 0, 0],
            linkJointTypes=[pb.JOINT_REVOLUTE, pb.JOINT_REVOLUTE, pb.JOINT_FIXED],
            linkJointAxis=[[0, 1, 0], [0, 1, 0], [0, 0, 1]],
        )
        m, w = spec.wheel_mass, spec.wheel_width
        cylinder_inertia = [m * (3 * r * r + w * w) / 12, m * r * r / 2, m * (3 * r * r + w * w) / 12]
        for wheel_link in (0, 1):
            # spinning (torsional) friction stands in for the scrub of a wheel's contact patch, which the
            # sphere lacks: with 0.02 an in-place turn runs at the MuJoCo car's rate (5.07 vs 5.17 rad/s at 1 s)
            p.changeDynamics(
                car,
                wheel_link,
                lateralFriction=spec.friction,
                spinningFriction=0.02,
                jointDamping=0.0,
                localInertiaDiagonal=cylinder_inertia,
            )
        p.changeDynamics(car, 2, lateralFriction=0.0, spinningFriction=0.0, rollingFriction=0.0)  # the caster
        p.changeDynamics(car, -1, lateralFriction=spec.friction)
        for link in (-1, 0, 1, 2):  # Bullet damps every body by default (0.04); MuJoCo does not
            p.changeDynamics(car, link, linearDamping=0.0, angularDamping=0.0)
        return car

    def _com_offset(self, orientation) -> np.ndarray:
        """Where the chassis centre of mass sits from the axle centre, in world axes. PyBullet places and
        reports a base by its inertial frame; the task places and reads the car by its axle (as MuJoCo does)."""
        rotation = np.asarray(self.p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
        return rotation @ np.asarray(self._chassis_pos)

    def reset(self, car_xy, car_yaw: float, cube_xy, cube_yaw: float) -> None:
        p = self.p
        p.restoreState(self._state)
        # Bullet keeps the last episode's contact points (and their warm-started forces) across restoreState:
        # lift everything out of contact and let collision detection drop them, or a reset depends on history.
        for body in (self.car, self.cube):
            p.resetBasePositionAndOrientation(body, [0, 0, 50 + 5 * body], [0, 0, 0, 1])
        p.performCollisionDetection()
        orientation = p.getQuaternionFromEuler([0, 0, car_yaw])
        axle = np.array([car_xy[0], car_xy[1], self.spec.wheel_height])
        p.resetBasePositionAndOrientation(self.car, list(axle + self._com_offset(orientation)), orientation)
        p.resetBaseVelocity(self.car, [0, 0, 0], [0, 0, 0])
        for joint in (0, 1):
            p.resetJointState(self.car, joint, 0.0, 0.0)
        p.resetBasePositionAndOrientation(
            self.cube, [cube_xy[0], cube_xy[1], self.spec.cube_size / 2], p.getQuaternionFromEuler([0, 0, cube_yaw])
        )
        p.resetBaseVelocity(self.cube, [0, 0, 0], [0, 0, 0])

    def step(self, wheel_speeds: np.ndarray) -> None:
        """Runs one control step with target wheel speeds ``[left, right]`` (rad/s)."""
        p = self.p
        p.setJointMotorControlArray(
            self.car,
            [0, 1],
            self._pb.VELOCITY_CONTROL,
            targetVelocities=[float(v) for v in wheel_speeds],
            forces=[self.spec.max_wheel_torque] * 2,
        )
        for _ in range(self.spec.substeps):
            p.stepSimulation()

    def car_state(self) -> np.ndarray:
        """``[x, y, yaw, vx, vy, yaw rate]`` of the car (its base frame, at the axle)."""
        p = self.p
        position, orientation = p.getBasePositionAndOrientation(self.car)
        velocity, angular = p.getBaseVelocity(self.car)
        offset = self._com_offset(orientation)
        axle = np.asarray(position) - offset
        axle_velocity = np.asarray(velocity) - np.cross(angular, offset)
        yaw = p.getEulerFromQuaternion(orientation)[2]
        return np.array([axle[0], axle[1], yaw, axle_velocity[0], axle_velocity[1], angular[2]])

    def cube_state(self) -> np.ndarray:
        """``[x, y, yaw]`` of the cube."""
        position, orientation = self.p.getBasePositionAndOrientation(self.cube)
        return np.array([position[0], position[1], self.p.getEulerFromQuaternion(orientation)[2]])

    def wheel_speeds(self) -> np.ndarray:
        return np.array([self.p.getJointState(self.car, joint)[1] for joint in (0, 1)])

    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        p, pb = self.p, self._pb
        x, y = self.car_state()[:2]
        view = p.computeViewMatrixFromYawPitchRoll([x, y, 0], 6.0, 0.0, -60.0, 0.0, 2)
        projection = p.computeProjectionMatrixFOV(60, width / height, 0.1, 50)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection, renderer=pb.ER_TINY_RENDERER)
        return np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3])

    def close(self) -> None:
        try:
            self.p.disconnect()
        except Exception:  # noqa: BLE001 - already disconnected
            pass
