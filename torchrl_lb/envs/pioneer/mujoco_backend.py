"""MuJoCo physics for the Pioneer task: the car (chassis, two velocity-controlled wheels, a caster), the cube
and the walled arena, built from :class:`PioneerSpec` as an MJCF model."""

from __future__ import annotations

import numpy as np

from torchrl_lb.envs.pioneer.spec import PioneerSpec

__all__ = ["MujocoBackend"]


def _model_xml(spec: PioneerSpec) -> str:
    lx, ly, lz = (s / 2 for s in spec.chassis_size)
    r, w, track = spec.wheel_radius, spec.wheel_width, spec.track
    caster_z = spec.caster_radius - spec.wheel_height  # caster touches the floor
    half, t, h = spec.arena_size / 2, spec.wall_thickness / 2, spec.wall_height / 2
    walls = "".join(
        f'<geom name="wall{i}" type="box" pos="{x} {y} {h}" size="{sx} {sy} {h}" rgba=".6 .6 .6 1"/>'
        for i, (x, y, sx, sy) in enumerate(
            [
                (half + t, 0, t, half + 2 * t),
                (-half - t, 0, t, half + 2 * t),
                (0, half + t, half + 2 * t, t),
                (0, -half - t, half + 2 * t, t),
            ]
        )
    )
    c = spec.cube_size / 2
    return f"""
<mujoco model="pioneer">
  <option timestep="{spec.physics_dt}" integrator="implicitfast"/>
  <default><geom friction="{spec.friction} 0.005 0.0001" solref="0.02 1"/></default>
  <visual><global offwidth="640" offheight="480"/></visual>
  <worldbody>
    <light pos="0 0 8" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="{half + 1} {half + 1} 0.1" rgba=".85 .85 .8 1"/>
    {walls}
    <body name="car" pos="0 0 {spec.wheel_height}">
      <freejoint name="car"/>
      <geom name="chassis" type="box" size="{lx} {ly} {lz}" pos="{-spec.chassis_shift} 0 {lz - r + 0.05}"
            mass="{spec.chassis_mass}" rgba=".8 .2 .1 1"/>
      <geom name="caster" type="sphere" size="{spec.caster_radius}" pos="{-spec.caster_offset} 0 {caster_z}"
            mass="{spec.caster_mass}" friction="0 0 0" condim="1" priority="1"/>
      <body name="left_wheel" pos="0 {track / 2} 0">
        <joint name="left" type="hinge" axis="0 1 0"/>
        <geom type="cylinder" size="{r} {w / 2}" euler="90 0 0" mass="{spec.wheel_mass}" rgba=".1 .1 .1 1"/>
      </body>
      <body name="right_wheel" pos="0 {-track / 2} 0">
        <joint name="right" type="hinge" axis="0 1 0"/>
        <geom type="cylinder" size="{r} {w / 2}" euler="90 0 0" mass="{spec.wheel_mass}" rgba=".1 .1 .1 1"/>
      </body>
    </body>
    <body name="cube" pos="2 0 {c}">
      <freejoint name="cube"/>
      <geom name="cube" type="box" size="{c} {c} {c}" mass="{spec.cube_mass}" rgba=".1 .4 .9 1"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" joint="left" kv="{spec.max_wheel_torque * 10}"
              forcerange="{-spec.max_wheel_torque} {spec.max_wheel_torque}" forcelimited="true"/>
    <velocity name="right" joint="right" kv="{spec.max_wheel_torque * 10}"
              forcerange="{-spec.max_wheel_torque} {spec.max_wheel_torque}" forcelimited="true"/>
  </actuator>
</mujoco>"""


class MujocoBackend:
    """Places, steps and reads the Pioneer scene in MuJoCo. Positions are planar: ``(x, y)``, yaw in radians."""

    def __init__(self, spec: PioneerSpec) -> None:
        import mujoco

        self._mujoco = mujoco
        self.spec = spec
        self.model = mujoco.MjModel.from_xml_string(_model_xml(spec))
        self.data = mujoco.MjData(self.model)
        self._car_q = self.model.jnt_qposadr[self.model.joint("car").id]
        self._car_v = self.model.jnt_dofadr[self.model.joint("car").id]
        self._cube_q = self.model.jnt_qposadr[self.model.joint("cube").id]
        self._cube_v = self.model.jnt_dofadr[self.model.joint("cube").id]
        self._wheels_v = [self.model.jnt_dofadr[self.model.joint(n).id] for n in ("left", "right")]
        self._renderer = None

    def reset(self, car_xy, car_yaw: float, cube_xy, cube_yaw: float) -> None:
        mujoco = self._mujoco
        mujoco.mj_resetData(self.model, self.data)
        q = self.data.qpos
        q[self._car_q : self._car_q + 3] = [car_xy[0], car_xy[1], self.spec.wheel_height]
        q[self._car_q + 3 : self._car_q + 7] = [np.cos(car_yaw / 2), 0, 0, np.sin(car_yaw / 2)]
        q[self._cube_q : self._cube_q + 3] = [cube_xy[0], cube_xy[1], self.spec.cube_size / 2]
        q[self._cube_q + 3 : self._cube_q + 7] = [np.cos(cube_yaw / 2), 0, 0, np.sin(cube_yaw / 2)]
        mujoco.mj_forward(self.model, self.data)

    def step(self, wheel_speeds: np.ndarray) -> None:
        """Runs one control step with target wheel speeds ``[left, right]`` (rad/s)."""
        self.data.ctrl[:] = wheel_speeds
        self._mujoco.mj_step(self.model, self.data, nstep=self.spec.substeps)

    def car_state(self) -> np.ndarray:
        """``[x, y, yaw, vx, vy, yaw rate]`` of the chassis."""
        q, v = self.data.qpos, self.data.qvel
        w, _, _, z = q[self._car_q + 3 : self._car_q + 7]
        yaw = (2 * np.arctan2(z, w) + np.pi) % (2 * np.pi) - np.pi
        return np.array(
            [q[self._car_q], q[self._car_q + 1], yaw, v[self._car_v], v[self._car_v + 1], v[self._car_v + 5]]
        )

    def cube_state(self) -> np.ndarray:
        """``[x, y, yaw]`` of the cube."""
        q = self.data.qpos
        w, x, y, z = q[self._cube_q + 3 : self._cube_q + 7]
        yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return np.array([q[self._cube_q], q[self._cube_q + 1], yaw])

    def wheel_speeds(self) -> np.ndarray:
        return np.array([self.data.qvel[i] for i in self._wheels_v])

    def render(self, width: int = 640, height: int = 480) -> np.ndarray:
        if self._renderer is None:
            self._renderer = self._mujoco.Renderer(self.model, height, width)
        camera = self._mujoco.MjvCamera()
        camera.lookat[:] = [*self.car_state()[:2], 0]
        camera.distance, camera.elevation, camera.azimuth = 6.0, -60.0, 90.0
        self._renderer.update_scene(self.data, camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
