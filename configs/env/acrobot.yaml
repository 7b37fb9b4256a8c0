# Sparse reward (-1 a step until the tip swings above the line), discrete actions, 500-step limit.
name: Acrobot-v1
max_episode_steps: null
reward_threshold: -100  # gymnasium's 'solved' return
