# @package _global_
# A debug-sized RRF sweep (a few minutes on 2 cores): network size x leaf budget, Adam.
#   python -m experiments.train_rrf +sweep=rrf_small     (a multirun: hydra.mode is MULTIRUN, -m optional)
#   python -m experiments.gather sweep=rrf_small          (runs it, times and scores a frame per run, path
#                                                          tracer at a range of spp; results.csv + figures)
# Every run writes runs/sweeps/rrf_small/<scene>/<job number>/metrics.json (+ model.npz, .hydra/overrides.yaml).
# Every built-in scene in one go: python -m experiments.gather sweep=rrf_small -- scene=cornell_box,cornell_glossy,textured_room
defaults:
  - override /preset: debug

data:              # a little more data than the debug preset: 12 x 3 views of 32 x 32 samples
  train_lights: 12
  train_cameras: 3
  width: 32
  height: 32
partition:
  split_rule: box  # the box's middle, as preset=fixed (docs/results/sweeps.md's figures)
  max_depth: 4     # room for 16 leaves
  min_samples: 64
  error_threshold: 0.02
  noise_factor: 0  # the leaf budget is the axis: no noise stop (debug-sized 32-spp targets are all noise)
train:
  iterations: 300

hydra:
  mode: MULTIRUN
  sweep:
    dir: runs/sweeps/rrf_small
    subdir: ${scene.name}/${hydra.job.num}
  sweeper:
    params:
      model.hidden: "[10,5],[20,10],[40,20],[64,32]"
      partition.max_leaves: 1,4,16
