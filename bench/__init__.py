"""The benchmark harnesses; their entry points live in ``experiments/``. A run takes the command's
config and builds its scene, camera and model with ``rrf.realtime.from_config``; the measurement and
report library they share is ``report`` (timing rounds, summaries, the equal-error ladder, tables,
figures, provenance).

- ``rrf`` + ``rrf_run`` + ``rrf_report`` (bench_rrf), with ``seams`` (the seam figure);
- ``reproject`` (a package: bench_reproject; methods timed by ``reproject.evaluate.method_outputs``);
- ``scaling`` (bench_scaling);
- ``results`` + ``results_plots`` (gather's records, table and figures), ``sweeps`` (sweep command
  lines, evaluation of sweep runs); ``room_leaks`` (leak count of the built-in rooms).
"""
