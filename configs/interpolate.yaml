# python -m experiments.interpolate prev=A.exr next=B.exr n=N out_dir=DIR [reproject.eps1=..]
defaults:
  - schema
  - reproject: default
  - override hydra/job_logging: stdout
  - _self_

prev: null      # I-frame at t with R,G,B,Z,fwd.*
next: null      # I-frame at t+1 with R,G,B,Z,bwd.*
n: 2            # B-frames at alpha = k/n, k = 1..n-1
out_dir: null   # writes b_K.exr and interpolate.json

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
