# The baseline: the loss's plain TD(0) target.
name: none
