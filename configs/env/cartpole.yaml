# Dense reward, discrete actions: the quick sanity task.
name: CartPole-v1
max_episode_steps: null
reward_threshold: 475  # gymnasium's 'solved' return
