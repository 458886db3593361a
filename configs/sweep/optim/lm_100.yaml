# @package _global_
# Optimiser setting for +sweep=rrf_optimizer (or any run: +sweep/optim=lm_100).
train:
  optimizer: lm
  iterations: 100
