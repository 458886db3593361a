"""The measurement and report library that benchmarks, the sequence and the analysis share: the timer's
rounds and rates (``timing``), summaries and fronts (``summary``), the one equal-error spp ladder
(``ladder``), Markdown and CSV tables (``tables``), figures and PNGs (``figures``), a frame against its
reference and the side-by-side picture (``compare``, ``side_by_side``), and what a results file records
about its run (``provenance``). Imports nothing of the project but ``frames``."""
