"""Hand-written controllers for Push and PushReach: they show the tasks are solvable with this physics, and
serve as a sanity check of the environments (not as learners)."""

from __future__ import annotations

import numpy as np

__all__ = ["push_action", "push_reach_action"]

_BEHIND = 0.5  # where the car lines up, behind the cube (centre to car axle)
_SPEED = 0.35  # forward command while driving (x 30 rad/s x 0.11 m: about 1.2 m/s)


def _wrap(angle: float) -> float:
    return (angle + np.pi) % (2 * np.pi) - np.pi


def _drive_to(car: np.ndarray, yaw: float, yaw_rate: float, target: np.ndarray, speed: float = _SPEED) -> np.ndarray:
    """Differential-drive steering to ``target``: turn toward it (a PD law on the heading, damped by the yaw
    rate), go forward once roughly facing it."""
    delta = target - car
    error = _wrap(np.arctan2(delta[1], delta[0]) - yaw)
    forward = speed * max(0.0, np.cos(error)) ** 2 * min(1.0, np.linalg.norm(delta) / 0.3 + 0.3)
    turn = np.clip(0.6 * error - 0.12 * yaw_rate, -0.4, 0.4)
    return np.clip([forward - turn, forward + turn], -1.0, 1.0)


def _around_cube(car: np.ndarray, cube: np.ndarray, target: np.ndarray) -> np.ndarray:
    """``target``, or a waypoint beside the cube when the straight path to it would hit the cube."""
    path = target - car
    length = np.linalg.norm(path)
    if length < 1e-6:
        return target
    along = np.clip(np.dot(cube - car, path) / length, 0.0, length)
    closest = car + path / length * along
    if np.linalg.norm(cube - closest) > 0.45 or np.linalg.norm(target - cube) < 0.3:
        return target
    side = cube - closest
    side = side / (np.linalg.norm(side) + 1e-9)
    return cube - side * 0.75  # pass on the car's side of the cube


def _push(car: np.ndarray, yaw: float, yaw_rate: float, cube: np.ndarray, goal: np.ndarray) -> np.ndarray:
    direction = goal - cube
    direction = direction / (np.linalg.norm(direction) + 1e-9)
    behind = cube - direction * _BEHIND
    offset = car - cube
    lateral = abs(direction[0] * offset[1] - direction[1] * offset[0])
    heading = abs(_wrap(np.arctan2(direction[1], direction[0]) - yaw))
    if np.dot(offset, direction) < -0.3 and lateral < 0.15 and heading < 0.5:
        # lined up: push, steering through the cube's centre along the cube-goal line (keeps it centred)
        return _drive_to(car, yaw, yaw_rate, cube + direction * 0.4, speed=0.25)
    return _drive_to(car, yaw, yaw_rate, _around_cube(car, cube, behind))


def push_action(observation: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Push: line up behind the cube on the goal's line, then push it through the goal."""
    car, yaw, yaw_rate, cube = (
        observation[:2],
        np.arctan2(observation[3], observation[2]),
        observation[6],
        observation[7:9],
    )
    return _push(car, yaw, yaw_rate, cube, desired_goal)


def push_reach_action(observation: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """PushReach: push the cube onto its goal, then drive the car to its own goal around the cube."""
    car, yaw, yaw_rate, cube = (
        observation[:2],
        np.arctan2(observation[3], observation[2]),
        observation[6],
        observation[7:9],
    )
    car_goal, cube_goal = desired_goal[:2], desired_goal[2:]
    if np.linalg.norm(cube - cube_goal) > 0.2:
        return _push(car, yaw, yaw_rate, cube, cube_goal)
    facing_cube = np.cos(_wrap(np.arctan2(*(cube - car)[::-1]) - yaw)) > 0.5
    if np.linalg.norm(cube - car) < 0.7 and facing_cube and np.linalg.norm(car_goal - car) > 0.3:
        return np.array([-0.3, -0.3])  # back off the cube before turning away, or the chassis sweeps it
    return _drive_to(car, yaw, yaw_rate, _around_cube(car, cube, car_goal))
