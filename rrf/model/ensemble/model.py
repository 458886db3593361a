"""The RRF model: a kd-tree over position with one small network per leaf, and its reference prediction.

:class:`RRFModel` is a pytree (arrays as data, the layout as static metadata); :class:`LeafNets` is
the part of it the prediction kernels read. :func:`predict_gather` evaluates each sample's own leaf
network by a per-sample parameter gather: slow, the reference the grouped kernels are tested against.

Conventions: X columns follow ``model.attributes`` (position first, world units); outputs are
indirect linear RGB radiance for a unit white point light.
"""
from __future__ import annotations

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from rrf.model import features, mlp, normalize, partition


class LeafNets(NamedTuple):
    """The per-leaf arrays the prediction kernels read (the :class:`RRFModel` fields of the same
    names): stacked network parameters and the input and output normalisation."""

    params: tuple
    in_center: np.ndarray
    in_scale: np.ndarray
    out_mean: np.ndarray
    out_scale: np.ndarray


@partial(
    jax.tree_util.register_dataclass,
    data_fields=["tree", "params", "in_center", "in_scale", "out_mean", "out_scale"],
    meta_fields=["attributes", "hidden", "clip", "overlap"],
)
@dataclasses.dataclass(frozen=True)
class RRFModel:
    """A fitted RRF (a pytree; metadata static).

    tree: KDTree over position; params: stacked MLP parameters (rrf.model.mlp Flax variables with
    kernels (L, a, b) and biases (L, b));
    in_center, in_scale (L, D): x_n = clip((x - in_center) * in_scale, -clip, clip);
    out_mean (L, 3), out_scale (L,): radiance = net(x_n) * out_scale + out_mean;
    attributes: ((name, width), ...) of X's columns; hidden: hidden layer sizes; clip: input clip;
    overlap: each leaf trained on its box grown by this fraction of its extent per side (the region
    render-time leaf blending may use, :func:`blend_slots`; 0: no blending).
    """

    tree: partition.KDTree
    params: tuple
    in_center: np.ndarray
    in_scale: np.ndarray
    out_mean: np.ndarray
    out_scale: np.ndarray
    attributes: tuple
    hidden: tuple
    clip: float
    overlap: float = 0.0

    @property
    def num_leaves(self) -> int:
        return int(np.shape(self.out_scale)[0])

    @property
    def in_dim(self) -> int:
        return features.total_width(self.attributes)

    @property
    def num_params(self) -> int:
        """Network parameters over all leaves."""
        return self.num_leaves * mlp.num_params(self.in_dim, self.hidden)

    @property
    def model_bytes(self) -> int:
        """float32/int32 bytes of parameters, normalisation arrays and tree arrays."""
        norm = sum(int(np.prod(np.shape(a))) for a in (self.in_center, self.in_scale, self.out_mean, self.out_scale))
        return 4 * (self.num_params + norm) + self.tree.nbytes()

    def to_numpy(self) -> "RRFModel":
        return jax.tree_util.tree_map(np.asarray, self)

    @property
    def nets(self) -> LeafNets:
        """The arrays the prediction kernels read."""
        return LeafNets(self.params, self.in_center, self.in_scale, self.out_mean, self.out_scale)


@partial(jax.jit, static_argnames=("clip",))
def _gather_kernel(nets: LeafNets, leaf, X, clip):
    """Outputs (N, 3): sample i through leaf ``leaf[i]``'s network, its parameters gathered per sample."""
    params, c, s, m, os = nets

    def one(l, x):
        p = jax.tree_util.tree_map(lambda a: a[l], params)
        return mlp.apply(p, normalize.apply_inputs(x, c[l], s[l], clip)) * os[l] + m[l]

    return jax.vmap(one)(leaf, X)


def predict_gather(model: RRFModel, X) -> jax.Array:
    """Reference prediction (N, 3): per-sample leaf lookup and per-sample parameter gather."""
    X = jnp.asarray(X, jnp.float32)
    leaf = partition.lookup(model.tree, X[:, :3])
    return _gather_kernel(model.nets, leaf, X, clip=model.clip)
