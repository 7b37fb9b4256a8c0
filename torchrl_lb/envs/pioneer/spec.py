"""The Pioneer 2dx task as specified (paper Section 5.1.3; the authors' SocialBot Gazebo task), shared by both
physics backends: dimensions and masses in SI units, the arena, control and timing."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PioneerSpec:
    # chassis box (length x width x height), mass
    chassis_size: tuple[float, float, float] = (0.445, 0.277, 0.17)
    chassis_mass: float = 5.67
    # two driven wheels: radius, width, mass, distance between their centres (track)
    wheel_radius: float = 0.11
    wheel_width: float = 0.05
    wheel_mass: float = 1.5
    track: float = 0.34
    # a frictionless caster sphere under the rear of the chassis
    caster_radius: float = 0.04
    caster_mass: float = 0.1
    # the chassis centre sits this far behind the axle, so the centre of mass lies between wheels and caster
    chassis_shift: float = 0.05
    # the cube to push
    cube_size: float = 0.3
    cube_mass: float = 0.217
    # actions in [-1, 1] -> target wheel speeds, realised under a torque limit
    max_wheel_speed: float = 30.0  # rad/s
    max_wheel_torque: float = 1.0  # N m
    # timing: one env step is control_dt, simulated in `substeps` physics steps
    control_dt: float = 0.1
    substeps: int = 10
    # the walled arena, centred at the origin
    arena_size: float = 10.0
    wall_thickness: float = 0.1
    wall_height: float = 0.5
    friction: float = 1.0  # wheels, floor, cube

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.substeps

    @property
    def wheel_height(self) -> float:
        """Height of the wheel axles (and of the chassis centre) above the floor."""
        return self.wheel_radius

    @property
    def caster_offset(self) -> float:
        """How far behind the axle the caster sits (at the rear edge of the chassis)."""
        return self.chassis_shift + self.chassis_size[0] / 2 - self.caster_radius


SPEC = PioneerSpec()
