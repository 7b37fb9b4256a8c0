# Sparse +100 at the flag, small action cost, continuous actions, 999-step limit.
name: MountainCarContinuous-v0
max_episode_steps: null
reward_threshold: 90
