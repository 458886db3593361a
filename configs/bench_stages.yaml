# python -m experiments.bench_stages [preset=debug] [bench.scenes=[cornell_box,plant]] ['+bench.budgets={plant:reduced}']
# Schema: experiments/bench_schemas.py BenchStagesConfig. Per scene its model (the model cache, trained now
# when missing) at bench.budgets' budget, then every scene's 512x512 frame in motion in interleaved rounds.
# bench.budget_sections.debug: the debug preset as Hydra composes it; reduced: a smaller training (fewer
# views, fewer samples per pixel, fewer Adam steps) for a machine where the default takes too long; fixed:
# preset=fixed's training (configs/preset/fixed.yaml), e.g. '+bench.budgets={kitchen:fixed}'; adaptive: preset=adaptive's.
defaults:
  - bench_stages_schema
  - scene: cornell_box
  - _self_
  - preset: none
  - optional preset_section/camera@camera: ${preset}
  - optional preset_section/data@data: ${preset}
  - optional preset_section/model@model: ${preset}
  - optional preset_section/partition@partition: ${preset}
  - optional preset_section/train@train: ${preset}
  - optional preset_section/render@render: ${preset}
  - optional preset_bench_stages: ${preset}
  - preset_section/data@bench.budget_sections.debug.data: debug
  - preset_section/model@bench.budget_sections.debug.model: debug
  - preset_section/partition@bench.budget_sections.debug.partition: debug
  - preset_section/train@bench.budget_sections.debug.train: debug
  - preset_section/data@bench.budget_sections.fixed.data: fixed
  - preset_section/partition@bench.budget_sections.fixed.partition: fixed
  - preset_section/data@bench.budget_sections.adaptive.data: adaptive
  - preset_section/partition@bench.budget_sections.adaptive.partition: adaptive
  - override hydra/job_logging: stdout

camera:            # the paper's frame size
  width: 512
  height: 512
render:
  repeats: 7       # timed rounds of every scene after a warm-up
bench:
  budgets: {}      # every scene at the default training; e.g. '+bench.budgets={kitchen:reduced}' on a small machine
  budget_sections:
    reduced:       # a sixth of the default views, a quarter of the spp, a third of the Adam steps
      data:
        train_lights: 12
        train_cameras: 4
        spp: 128
      train:
        iterations: 500

hydra:
  run:
    dir: runs/bench_stages/${now:%Y%m%d-%H%M%S}
  output_subdir: .hydra
  job:
    chdir: false
