# @package _global_
# preset=debug for bench_scene_load: scenes of 10 and 100 shapes, two timed loads each.
scene_load:
  counts: [10, 100]
  repeats: 2
  gbuffer_size: 32
