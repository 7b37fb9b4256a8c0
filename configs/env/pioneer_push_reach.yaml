# PioneerPushReach-v0 (this package's Pioneer 2dx task; `pip install -e ".[pioneer]"`): reward -1 a step, 0 and termination
# within 0.5 m of the goal, truncation at 200 steps. make_kwargs.backend: mujoco (default, fast) or pybullet.
name: PioneerPushReach-v0
gym_module: torchrl_lb.envs.pioneer
make_kwargs:
  backend: mujoco
max_episode_steps: null
goal_env: true
episodic: true  # the env terminates at success itself
info_keys: [is_success]
