# @package _global_
# Training data: samples per pixel of the indirect targets x number of training lights (sample count):
#   python -m experiments.train_rrf +sweep=rrf_data [scene=..]
# Every point generates (and caches under data.cache_dir) its own dataset.
hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/rrf_data
    subdir: ${scene.name}/${hydra.job.num}
  sweeper:
    params:
      data.spp: 32,128,512
      data.train_lights: 6,12,24,48
