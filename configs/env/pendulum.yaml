# Dense reward in [-16.3, 0], continuous torque, 200-step time limit and no termination: the quick
# continuous-action task on which DDPG, TD3 and SAC all learn in a few CPU minutes. Episodes only ever
# truncate, so lb-DR bounds them with the reward floor below.
name: Pendulum-v1
max_episode_steps: null
reward_threshold: -200
reward_floor: -16.2736044  # the worst reward, -(pi^2 + 0.1 * 8^2 + 0.001 * 2^2): the lb_dr tail bound
