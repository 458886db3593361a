# python -m experiments.compare A.exr REF.exr [out=FILE.png]   (or a=A.exr ref=REF.exr)
# Schema: experiments/config.py CompareConfig (a, ref, out).
defaults:
  - compare_schema
  - override hydra/job_logging: stdout
  - _self_

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
