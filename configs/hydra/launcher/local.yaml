# Local parallel sweeps: python -m experiments.train_rrf +sweep=NAME hydra/launcher=local
# (Hydra's joblib launcher, hydra-joblib-launcher, installed with the project). Each job is a separate
# process; on a small machine give each job fewer threads, e.g. backend.threads=1, and keep n_jobs at
# about cores / threads per job. JAX (XLA) uses every core in each process regardless.
defaults:
  - joblib

n_jobs: 2
backend: loky
prefer: processes
