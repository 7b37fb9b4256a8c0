# Atlantis, as in the paper: deterministic ALE (AtlantisNoFrameskip-v4: no sticky actions), 4-frame action repeat,
# 84x84 grey frames stacked by 4 (stored uint8), life loss as termination for the TD target and the stored
# return; evaluation plays full games. `pip install -e ".[atari]"`.
kind: atari
name: AtlantisNoFrameskip-v4
frame_skip: 4
clip_rewards: true  # rewards clipped to [-1, 1] for training (the paper's lb-DR runs turn this off)
repeat_action_probability: null  # null: the env's own (0 here; ALE/*-v5 ids default to 0.25, which lb-DR refuses)
terminated_key: end-of-life
max_episode_steps: null
