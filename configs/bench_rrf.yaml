# python -m experiments.bench_rrf [preset=debug] [bench.scenes=[cornell_box]] [bench.*=..]
# Schema: experiments/bench_schemas.py BenchRrfConfig (the sections it reads, spp, resume and bench.*).
# _self_ comes before the preset so preset=debug also shrinks the sizes set here; preset_bench_rrf/<preset>
# shrinks the bench section with it. bench.budget_sections.debug: the debug preset as Hydra composes it
# (the training budget "debug" is its data, model, partition and train sections); bench.budget_sections.fixed:
# preset=fixed's (configs/preset/fixed.yaml), e.g. bench.budgets=[fixed]; adaptive: preset=adaptive's.
defaults:
  - bench_rrf_schema
  - scene: cornell_box
  - _self_
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_section/data@data: ${preset}
  - optional preset_section/model@model: ${preset}
  - optional preset_section/partition@partition: ${preset}
  - optional preset_section/train@train: ${preset}
  - optional preset_section/render@render: ${preset}
  - optional preset_bench_rrf: ${preset}
  - preset_section/data@bench.budget_sections.debug.data: debug
  - preset_section/model@bench.budget_sections.debug.model: debug
  - preset_section/partition@bench.budget_sections.debug.partition: debug
  - preset_section/train@bench.budget_sections.debug.train: debug
  - preset_section/data@bench.budget_sections.fixed.data: fixed
  - preset_section/partition@bench.budget_sections.fixed.partition: fixed
  - preset_section/data@bench.budget_sections.adaptive.data: adaptive
  - preset_section/partition@bench.budget_sections.adaptive.partition: adaptive
  - override hydra/job_logging: stdout

camera:            # RRF frame, rates, stage timing and equal-quality comparison (the paper's size)
  width: 512
  height: 512
render:
  repeats: 7       # timed renders after a warm-up (stage table)

hydra:
  run:
    dir: runs/bench_rrf/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
