# Dense reward, discrete actions: the quick sanity task.
name: CartPole-v1
max_episode_steps: null
