# SLURM cluster sweeps through submitit: one array job, one task per sweep point.
#   hydra-submitit-launcher: the project's "cluster" extra (scripts/setup.sh installs it; pip install -e ".[cluster]")
# The same plugin's submitit_local launcher runs a sweep on one machine (tests/test_launcher.py):
#   python -m experiments.train_rrf -m hydra/launcher=submitit_local model.hidden=[10,5],[20,10] preset=debug
#   python -m experiments.train_rrf +sweep=rrf_network hydra/launcher=slurm hydra.launcher.partition=gpu
# Every job runs this repository's code from a shared file system (same path on the nodes) and writes
# its run directory under hydra.sweep.dir; gather afterwards with python -m experiments.gather DIR.
# Training data is cached per spec under data.cache_dir: put it on the shared file system and generate
# it once first (one job per scene/data spec), or the jobs of a sweep regenerate it concurrently.
# One scene's data and fit over array jobs (experiments.train_rrf_cluster): docs/cluster.md.
# Keys: https://hydra.cc/docs/plugins/submitit_launcher/
defaults:
  - submitit_slurm

timeout_min: 240
nodes: 1
tasks_per_node: 1
cpus_per_task: 8
gpus_per_node: 1        # backend.devices=-1 shards the leaf training over the GPUs (rrf.sharding)
mem_gb: 32
partition: null         # your cluster's partition
qos: null
account: null
array_parallelism: 64   # at most this many sweep points running at once
setup:                  # shell lines run before each job
  - export XLA_PYTHON_CLIENT_PREALLOCATE=false
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
