"""A random RRF over the built-in room for renderer tests that need a model but no training."""
import jax
import numpy as np

from rrf.model import ensemble, mlp, partition


def random_rrf(attributes, seed: int = 0, depth: int = 3, hidden=(8, 4)) -> ensemble.RRFModel:
    """2**depth leaves over [-1.01, 1.01]^3, seeded random networks and normalisations; its inputs
    are laid out by ``attributes`` ((name, width), ...)."""
    rng = np.random.default_rng(seed)
    tree = partition.uniform_tree([-1.01, -1.01, -1.01], [1.01, 1.01, 1.01], depth)
    L, D = tree.num_leaves, sum(int(w) for _, w in attributes)
    params = jax.tree_util.tree_map(np.asarray, mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, hidden))
    f = lambda *s: rng.uniform(*s).astype(np.float32)  # noqa: E731
    return ensemble.RRFModel(tree, params, f(-0.2, 0.2, (L, D)), f(0.5, 1.5, (L, D)), f(0.0, 0.05, (L, 3)),
                             f(0.01, 0.02, (L,)), tuple(attributes), hidden, 2.0)
