# Self-imitation style: bound the value, not the target. The TD loss plus coef * relu(f - Q)^2 with f the stored
# discounted return (Oh et al., 2018); an over-estimating Q gets no push back from it (paper, Section 4.2).
name: q_lb
coef: 1.0
reward_floor: ${oc.select:env.reward_floor,null}
allow_stochastic: false
