# @package _global_
# Optimiser setting for +sweep=rrf_optimizer (or any run: +sweep/optim=lm_25).
train:
  optimizer: lm
  iterations: 25
