"""Pioneer Push / PushReach: the goal-env API, determinism, and physics sanity on both backends."""

import gymnasium as gym
import numpy as np
import pytest

import torchrl_lb.envs.pioneer  # noqa: F401  (registers the envs; MUJOCO_GL=egl is set in conftest.py)
from torchrl_lb.envs.pioneer import SPEC
from torchrl_lb.envs.pioneer.controller import push_action, push_reach_action

BACKENDS = ["mujoco", "pybullet"]


def make(backend, reach=False, **kwargs):
    return gym.make("PioneerPushReach-v0" if reach else "PioneerPush-v0", backend=backend, **kwargs)


def drive(env, action, steps):
    for _ in range(steps):
        env.step(action)
    return env.unwrapped.backend.car_state()


@pytest.mark.parametrize("backend", BACKENDS)
def test_goal_env_api(backend):
    env = make(backend)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"} and obs["observation"].shape == (12,)
    assert obs["achieved_goal"].shape == obs["desired_goal"].shape == (2,) and info["is_success"] == 0.0
    unwrapped = env.unwrapped
    achieved = np.array([[0.0, 0.0], [0.0, 0.49], [3.0, 4.0]])
    assert unwrapped.compute_reward(achieved, np.zeros((3, 2)), None).tolist() == [0.0, 0.0, -1.0]
    reach = make(backend, reach=True)
    obs, _ = reach.reset(seed=0)
    assert obs["achieved_goal"].shape == (4,)
    # the 4-d goal: success needs the L2 norm over car and cube together below 0.5
    assert reach.unwrapped.compute_reward(np.array([0.3, 0.0, 0.3, 0.0]), np.zeros(4), None) == 0.0
    assert reach.unwrapped.compute_reward(np.array([0.4, 0.0, 0.4, 0.0]), np.zeros(4), None) == -1.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_placements_follow_the_spec(backend):
    env = make(backend, reach=True)
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        car, cube = obs["observation"][:2], obs["observation"][7:9]
        car_goal, cube_goal = obs["desired_goal"][:2], obs["desired_goal"][2:]
        assert 0.49 <= np.linalg.norm(cube - car) <= 1.01
        assert 0.49 <= np.linalg.norm(cube_goal - cube) <= 1.01
        assert 0.49 <= np.linalg.norm(car_goal - cube_goal) <= 1.01
        assert np.all(np.abs(np.concatenate([car, cube, car_goal, cube_goal])) <= 4.5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_success_terminates_and_the_time_limit_truncates(backend):
    env = make(backend)
    obs, _ = env.reset(seed=1)
    unwrapped = env.unwrapped
    unwrapped.goal = obs["achieved_goal"] + np.array([0.3, 0.0])  # the cube already within 0.5 m
    _, reward, terminated, truncated, info = env.step([0.0, 0.0])
    assert (reward, terminated, truncated, info["is_success"]) == (0.0, True, False, 1.0)
    env.reset(seed=2)
    env.unwrapped.goal = np.array([100.0, 100.0])
    for step in range(100):
        _, reward, terminated, truncated, _ = env.step([0.0, 0.0])
        assert reward == -1.0 and not terminated
    assert truncated and step == 99  # 100 steps for Push
    reach = make(backend, reach=True)
    assert reach.spec.max_episode_steps == 200


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_reset_does_not_depend_on_earlier_episodes(backend):
    env = make(backend)
    rng = np.random.default_rng(1)
    first = None
    for _ in range(3):
        env.reset(seed=123)
        observation = np.stack([env.step([0.3, -0.7])[0]["observation"] for _ in range(5)])
        first = observation if first is None else first
        assert np.array_equal(observation, first)
        for _ in range(20):  # some history in between
            env.step(rng.uniform(-1, 1, 2))


@pytest.mark.parametrize("backend", BACKENDS)
def test_gymnasium_env_checker_passes(backend):
    from gymnasium.utils.env_checker import check_env

    check_env(make(backend).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_cube_never_starts_touching_the_car(backend):
    env = make(backend)
    for seed in range(150):
        obs, _ = env.reset(seed=seed)
        cube = env.unwrapped.backend.cube_state()
        env.step([0.0, 0.0])
        assert np.abs(env.unwrapped.backend.cube_state()[:2] - cube[:2]).max() < 1e-3, seed  # not pushed apart


def test_both_backends_drive_the_same_way():
    """Full speed ahead for 2 s, then a gentle turn: the two physics agree to a few centimetres."""
    states = {}
    for backend in BACKENDS:
        env = make(backend)
        env.reset(seed=0)
        env.unwrapped.backend.reset([-4.0, 0.0], 0.0, [3.0, 3.0], 0.0)
        drive(env, [1.0, 1.0], 20)
        states[backend] = drive(env, [0.3, 0.5], 10)
    assert np.abs(states["mujoco"][:2] - states["pybullet"][:2]).max() < 0.1
    assert abs(states["mujoco"][2] - states["pybullet"][2]) < 0.15


@pytest.mark.parametrize("backend", BACKENDS)
def test_same_seed_same_trajectory(backend):
    def trajectory():
        env = make(backend)
        env.reset(seed=7)
        rng = np.random.default_rng(0)
        return np.stack([env.step(rng.uniform(-1, 1, 2))[0]["observation"] for _ in range(30)])

    assert np.array_equal(trajectory(), trajectory())


@pytest.mark.parametrize("backend", BACKENDS)
def test_equal_wheel_commands_drive_straight_at_wheel_radius_times_speed(backend):
    env = make(backend)
    env.reset(seed=0)
    env.unwrapped.backend.reset([-4.0, 0.0], 0.0, [3.0, 3.0], 0.0)
    state = drive(env, [1.0, 1.0], 20)  # 2 s at the full command
    wheels = env.unwrapped.backend.wheel_speeds()
    assert abs(state[1]) < 0.05 and abs(state[2]) < 0.05  # straight: no sideways drift, no turn
    assert wheels.min() > 0.97 * SPEC.max_wheel_speed  # 30 rad/s reached under the 1 N m limit
    assert state[3] == pytest.approx(SPEC.wheel_radius * wheels.mean(), rel=0.1)  # rolling without slip


@pytest.mark.parametrize("backend", BACKENDS)
def test_opposite_wheel_commands_turn_in_place(backend):
    env = make(backend)
    env.reset(seed=0)
    env.unwrapped.backend.reset([0.0, 0.0], 0.0, [3.0, 3.0], 0.0)
    state = drive(env, [1.0, -1.0], 10)
    assert state[5] < -3.0  # left forward, right back: clockwise
    assert np.linalg.norm(state[:2]) < 0.15


@pytest.mark.parametrize("backend", BACKENDS)
def test_walls_keep_car_and_cube_inside(backend):
    env = make(backend)
    env.reset(seed=0)
    backend_ = env.unwrapped.backend
    backend_.reset([3.5, 0.0], 0.0, [4.2, 0.0], 0.0)  # full speed at the wall, pushing the cube into it
    for _ in range(60):
        env.step([1.0, 1.0])
        car, cube = backend_.car_state(), backend_.cube_state()
        assert np.all(np.abs(car[:2]) < 5.0) and np.all(np.abs(cube[:2]) < 5.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_car_pushes_the_cube(backend):
    env = make(backend)
    env.reset(seed=0)
    backend_ = env.unwrapped.backend
    backend_.reset([0.0, 0.0], 0.0, [0.6, 0.0], 0.0)
    for _ in range(15):
        env.step([0.3, 0.3])
    cube = backend_.cube_state()
    assert cube[0] > 1.2 and abs(cube[1]) < 0.3  # pushed forward, ahead of the car


@pytest.mark.parametrize("backend", BACKENDS)
def test_rgb_array_rendering(backend):
    env = make(backend, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 0


def solved_share(backend, reach, episodes=20):
    env = make(backend, reach=reach)
    controller = push_reach_action if reach else push_action
    solved = 0
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, _, terminated, truncated, _ = env.step(controller(obs["observation"], obs["desired_goal"]))
            if terminated or truncated:
                solved += terminated
                break
    return solved / episodes


@pytest.mark.parametrize("reach", [False, True], ids=["push", "push_reach"])
@pytest.mark.parametrize("backend", BACKENDS)
def test_a_hand_written_controller_solves_most_episodes(backend, reach):
    assert solved_share(backend, reach=reach) > 0.5


@pytest.mark.parametrize("backend", BACKENDS)
def test_contacts_are_stable_at_rest(backend):
    """With the chosen physics step (10 substeps of 10 ms), a car and cube left alone stay put: no jitter,
    no sinking through the floor, no creeping."""
    env = make(backend)
    env.reset(seed=0)
    backend_ = env.unwrapped.backend
    backend_.reset([1.0, -1.0], 0.7, [2.0, 0.5], 0.3)
    drive(env, [0.0, 0.0], 5)  # settle
    car, cube = backend_.car_state(), backend_.cube_state()
    drive(env, [0.0, 0.0], 50)
    assert np.abs(backend_.car_state()[:3] - car[:3]).max() < 0.01
    assert np.abs(backend_.cube_state() - cube).max() < 0.01
