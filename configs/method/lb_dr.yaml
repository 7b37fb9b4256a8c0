# Value target lower bounding with the discounted return-to-go: y <- (1 - alpha) y + alpha max(f, y).
name: lb_dr
alpha: 1.0
# A per-step reward floor r_min bounds truncated episodes too (partial return + gamma^L r_min / (1 - gamma));
# null bounds terminated episodes only, as the paper does. Env configs whose episodes never terminate (e.g.
# pendulum) declare their floor as env.reward_floor, which is used here unless overridden.
reward_floor: ${oc.select:env.reward_floor,null}
# lb-DR refuses stochastic envs (sticky actions) at alpha = 1: set true to accept the over-estimation.
allow_stochastic: false
