# gymnasium-robotics FetchReach (MuJoCo; `pip install -e ".[fetch]"`), episodic as in the paper: the episode
# terminates when the goal is reached (within 5 cm) and truncates, without terminating, at 50 steps.
name: FetchReach-v4
gym_module: gymnasium_robotics
max_episode_steps: null
goal_env: true
episodic: true
info_keys: [is_success]
