# Hindsight experience replay: a share her_ratio of each batch gets a future achieved goal (no bound).
name: her
her_ratio: 0.8
