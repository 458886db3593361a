# @package _global_
# Network size x partition error threshold at the default data budget (the paper's trade):
#   python -m experiments.train_rrf +sweep=rrf_network [scene=cornell_box,cornell_glossy,textured_room] [hydra/launcher=local|slurm]
#   python -m experiments.gather runs/sweeps/rrf_network evaluate=true   (or: gather sweep=rrf_network)
# 12 trainings; on 2 CPU cores each takes minutes (Adam); on a cluster use hydra/launcher=slurm.
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/rrf_network
    subdir: ${scene.name}/${hydra.job.num}
  sweeper:
    params:
      model.hidden: "[10,5],[20,10],[40,20],[64,32]"
      partition.error_threshold: 0.02,0.05,0.1
