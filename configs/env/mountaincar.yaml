# Sparse, delayed reward (-1 a step until the flag), discrete actions, 200-step limit.
name: MountainCar-v0
max_episode_steps: null
reward_threshold: -110
