"""Pioneer Push and PushReach as gymnasium goal environments (the gymnasium-robotics API), on either backend.

Push: push the cube to within 0.5 m of a goal on the ground. PushReach: push the cube to its goal and drive the
car to a second goal; success when the L2 norm of (achieved - desired) over the 4-d goal vector
``[car xy, cube xy]`` is below 0.5. Reward -1 per step, 0 with termination on success; the time limit (100 /
200 steps, set at registration) truncates.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from torchrl_lb.envs.pioneer.spec import SPEC, PioneerSpec

__all__ = ["PioneerEnv", "DISTANCE_THRESHOLD"]

DISTANCE_THRESHOLD = 0.5
_PLACEMENT = (0.5, 1.0)  # objects and goals at 0.5-1 m from what they are placed around
_MARGIN = 0.5  # keep placements this far inside the walls


def _make_backend(name: str, spec: PioneerSpec):
    if name == "mujoco":
        from torchrl_lb.envs.pioneer.mujoco_backend import MujocoBackend

        return MujocoBackend(spec)
    if name == "pybullet":
        from torchrl_lb.envs.pioneer.pybullet_backend import PybulletBackend

        return PybulletBackend(spec)
    raise ValueError(f"backend must be 'mujoco' or 'pybullet', got {name!r}.")


class PioneerEnv(gym.Env):
    """The Pioneer 2dx pushing task (``reach=False``: Push; ``reach=True``: PushReach).

    Observation (``observation``, 12-d): car ``[x, y, cos yaw, sin yaw, vx, vy, yaw rate]``, cube
    ``[x, y, cos yaw, sin yaw]`` and the mean wheel speed divided by the maximum. Action: 2-d in [-1, 1], the
    target speeds of the left and right wheels as a fraction of 30 rad/s.

    Args:
        reach: add the car's goal (PushReach).
        backend: ``"mujoco"`` (default, fast) or ``"pybullet"``.
        render_mode: ``"rgb_array"`` for offscreen frames.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, reach: bool = False, backend: str = "mujoco", render_mode: str | None = None, spec: PioneerSpec = SPEC
    ) -> None:
        self.reach = reach
        self.pioneer = spec
        self.backend_name = backend
        self.backend = _make_backend(backend, spec)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}.")
        self.render_mode = render_mode
        goal_dim = 4 if reach else 2
        box = lambda n: gym.spaces.Box(-np.inf, np.inf, shape=(n,), dtype=np.float64)  # noqa: E731
        self.observation_space = gym.spaces.Dict(
            {"observation": box(12), "achieved_goal": box(goal_dim), "desired_goal": box(goal_dim)}
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.goal = np.zeros(goal_dim)

    # ------------------------------------------------------------------ goal-env API
    def compute_reward(self, achieved_goal, desired_goal, info) -> np.ndarray:
        """-1 per step, 0 within 0.5 m (L2 over the whole goal vector); vectorised over leading dims."""
        distance = np.linalg.norm(np.asarray(achieved_goal) - np.asarray(desired_goal), axis=-1)
        return np.where(distance < DISTANCE_THRESHOLD, 0.0, -1.0)

    def _achieved(self) -> np.ndarray:
        cube = self.backend.cube_state()[:2]
        return np.concatenate([self.backend.car_state()[:2], cube]) if self.reach else cube

    def _obs(self) -> dict[str, np.ndarray]:
        x, y, yaw, vx, vy, wz = self.backend.car_state()
        cx, cy, cyaw = self.backend.cube_state()
        wheel = self.backend.wheel_speeds().mean() / self.pioneer.max_wheel_speed
        observation = np.array([x, y, np.cos(yaw), np.sin(yaw), vx, vy, wz, cx, cy, np.cos(cyaw), np.sin(cyaw), wheel])
        return {"observation": observation, "achieved_goal": self._achieved(), "desired_goal": self.goal.copy()}

    # ------------------------------------------------------------------ placement
    def _around(self, centre: np.ndarray) -> np.ndarray:
        """A point 0.5-1 m from ``centre`` in a random direction, inside the arena (rejection sampling)."""
        limit = self.pioneer.arena_size / 2 - _MARGIN
        while True:
            radius = self.np_random.uniform(*_PLACEMENT)
            angle = self.np_random.uniform(-np.pi, np.pi)
            point = centre + radius * np.array([np.cos(angle), np.sin(angle)])
            if np.all(np.abs(point) <= limit):
                return point

    def _overlaps_car(self, car: np.ndarray, car_yaw: float, cube: np.ndarray) -> bool:
        """Whether a cube at ``cube`` (any yaw: its circumscribed circle) would touch the car's footprint."""
        spec = self.pioneer
        c, s = np.cos(car_yaw), np.sin(car_yaw)
        dx, dy = cube - car
        local = np.array([c * dx + s * dy, -s * dx + c * dy])  # in the car's frame (x forward)
        half_length = spec.chassis_size[0] / 2
        half_width = spec.track / 2 + spec.wheel_width / 2
        centre_x = -spec.chassis_shift
        nearest = np.clip(local, [centre_x - half_length, -half_width], [centre_x + half_length, half_width])
        return bool(np.linalg.norm(local - nearest) < spec.cube_size / np.sqrt(2) + 0.02)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        super().reset(seed=seed)
        limit = self.pioneer.arena_size / 2 - _MARGIN
        car = self.np_random.uniform(-limit, limit, size=2)
        car_yaw = self.np_random.uniform(-np.pi, np.pi)
        cube = self._around(car)
        while self._overlaps_car(car, car_yaw, cube):  # a 0.5 m placement can touch the chassis corner
            cube = self._around(car)
        cube_goal = self._around(cube)
        self.goal = np.concatenate([self._around(cube_goal), cube_goal]) if self.reach else cube_goal
        self.backend.reset(car, car_yaw, cube, self.np_random.uniform(-np.pi, np.pi))
        obs = self._obs()
        return obs, {"is_success": np.float32(self._success(obs["achieved_goal"]))}

    def _success(self, achieved: np.ndarray) -> bool:
        return bool(self.compute_reward(achieved, self.goal, None) == 0.0)

    # ------------------------------------------------------------------ dynamics
    def step(self, action) -> tuple[dict, float, bool, bool, dict[str, Any]]:
        action = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.backend.step(action * self.pioneer.max_wheel_speed)
        obs = self._obs()
        reward = float(self.compute_reward(obs["achieved_goal"], self.goal, None))
        success = reward == 0.0
        return obs, reward, success, False, {"is_success": np.float32(success)}

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self.backend.render()
        return None

    def close(self) -> None:
        self.backend.close()
