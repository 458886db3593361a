# @package _global_
# Optimiser (Levenberg-Marquardt, the paper's, against Adam) at matched budgets x network size.
# An optimiser setting is a pair (optimizer, iterations): the options of the sweep/optim group.
#   python -m experiments.train_rrf +sweep=rrf_optimizer [scene=..]
# On 2 CPU cores LM costs seconds per iteration for [20,10] (J^T J per leaf); see TrainConfig.
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/rrf_optimizer
    subdir: ${scene.name}/${hydra.job.num}
  sweeper:
    params:
      +sweep/optim: lm_25,lm_100,adam_500,adam_1500,adam_5000
      model.hidden: "[10,5],[20,10]"
