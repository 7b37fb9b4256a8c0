# Value target lower bounding with the discounted return-to-go: y <- (1 - alpha) y + alpha max(f, y).
name: lb_dr
alpha: 1.0
reward_floor: null
