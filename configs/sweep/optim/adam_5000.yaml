# @package _global_
# Optimiser setting for +sweep=rrf_optimizer (or any run: +sweep/optim=adam_5000).
train:
  optimizer: adam
  iterations: 5000
