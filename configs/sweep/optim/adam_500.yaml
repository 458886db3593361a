# @package _global_
# Optimiser setting for +sweep=rrf_optimizer (or any run: +sweep/optim=adam_500).
train:
  optimizer: adam
  iterations: 500
