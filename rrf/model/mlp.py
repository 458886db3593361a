"""The one-network MLP as a Flax module: tanh hidden layers, linear RGB output.

Parameters are the module's Flax variables ``{"params": {"Dense_<i>": {"kernel": (in, out),
"bias": (out,)}}}``, layer 0 first. Stacked parameters for L leaves carry a leading leaf axis on
every array: the training steps run one network's code under ``jax.vmap`` over that axis, and the
grouped renderer kernel reads the stacked kernels and biases directly (:func:`layers`).
``apply`` works on normalised inputs (see normalize.py).

Initialisation: Glorot-normal kernels (std sqrt(2 / (fan_in + fan_out))), zero biases. Layer i
draws its kernel from ``jax.random.split(key, n_layers)[i]`` (not from Flax's own per-name key
derivation), so a seed gives the same parameters as the models trained before the Flax module.
"""
from __future__ import annotations

from typing import Any, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

DEFAULT_HIDDEN = (20, 10)


def layer_name(i: int) -> str:
    """Flax name of layer i (0 = first hidden layer)."""
    return f"Dense_{i}"


def layer_sizes(in_dim: int, hidden: Sequence[int], out_dim: int = 3) -> tuple[int, ...]:
    return (int(in_dim), *map(int, hidden), int(out_dim))


def num_params(in_dim: int, hidden: Sequence[int] = DEFAULT_HIDDEN, out_dim: int = 3) -> int:
    s = layer_sizes(in_dim, hidden, out_dim)
    return int(sum(a * b + b for a, b in zip(s[:-1], s[1:])))


def _glorot_normal(layer_key):
    """Kernel init drawing std * N(0, 1) from ``layer_key`` (the key Flax passes is not used)."""
    def init(_flax_key, shape, dtype=jnp.float32):
        std = np.sqrt(2.0 / (shape[0] + shape[1])).astype(np.float32)
        return std * jax.random.normal(layer_key, shape, dtype)

    return init


class MLP(nn.Module):
    """tanh(Dense) for each hidden width, then a linear Dense to ``out_dim`` (RGB).

    ``layer_keys`` (n_layers key array) is only read by :func:`init`: layer i's kernel is drawn
    from layer_keys[i]; None uses Flax's default Glorot-normal init with Flax's key derivation.
    """

    hidden: tuple[int, ...]
    out_dim: int = 3
    precision: Any = None
    layer_keys: Any = None

    @nn.compact
    def __call__(self, x):
        widths = (*self.hidden, self.out_dim)
        for i, width in enumerate(widths):
            kernel_init = (nn.initializers.variance_scaling(1.0, "fan_avg", "normal") if self.layer_keys is None
                           else _glorot_normal(self.layer_keys[i]))
            x = nn.Dense(width, kernel_init=kernel_init, bias_init=nn.initializers.zeros,
                         precision=self.precision, name=layer_name(i))(x)
            if i < len(widths) - 1:
                x = jnp.tanh(x)
        return x


def is_variables(tree) -> bool:
    """True for an MLP's Flax variables dict (one network or stacked)."""
    return isinstance(tree, dict) and set(tree) == {"params"} and isinstance(tree["params"], dict) \
        and layer_name(0) in tree["params"]


def num_layers(params) -> int:
    return len(params["params"])


def layers(params) -> tuple:
    """((kernel, bias), ...) in layer order; kernels (..., in, out), biases (..., out)."""
    p = params["params"]
    return tuple((p[layer_name(i)]["kernel"], p[layer_name(i)]["bias"]) for i in range(len(p)))


def from_layers(layer_arrays) -> dict:
    """Flax variables from ((kernel, bias), ...) in layer order."""
    return {"params": {layer_name(i): {"kernel": W, "bias": b} for i, (W, b) in enumerate(layer_arrays)}}


def module_for(params, precision=None) -> MLP:
    """The module of one network's parameters (widths read from the bias shapes)."""
    widths = [int(np.shape(b)[-1]) for _, b in layers(params)]
    return MLP(tuple(widths[:-1]), widths[-1], precision)


def init(key, in_dim: int, hidden: Sequence[int] = DEFAULT_HIDDEN, out_dim: int = 3) -> dict:
    """Parameters of one network: Glorot-normal kernels from split(key, n_layers), zero biases."""
    hidden = tuple(int(h) for h in hidden)
    keys = jax.random.split(key, len(hidden) + 1)
    return MLP(hidden, int(out_dim), layer_keys=keys).init(key, jnp.zeros((1, int(in_dim)), jnp.float32))


def init_stacked(keys, in_dim: int, hidden: Sequence[int] = DEFAULT_HIDDEN, out_dim: int = 3) -> dict:
    """Stacked parameters for keys (L, ...): every array gets a leading leaf axis."""
    return jax.vmap(lambda k: init(k, in_dim, hidden, out_dim))(keys)


@jax.jit
def apply_stacked(params, X):
    """Stacked networks (L, ...) each on its own inputs X (L, C, D): (L, C, out_dim)."""
    return jax.vmap(apply)(params, X)


def apply(params, x, precision=None):
    """Forward pass of ONE network: x (..., D) normalised -> (..., out_dim)."""
    return module_for(params, precision).apply(params, x)


def flatten(params):
    """(flat vector, unravel to Flax variables) for one network; the vector holds W0, b0, W1, b1, ...
    in layer order (each row-major), independent of the dict's key order."""
    flat, unravel_layers = ravel_pytree(layers(params))
    return flat, lambda v: from_layers(unravel_layers(v))


def reparametrize(params, in_gain, in_shift, out_gain, out_shift):
    """Rewrite one network so that it computes the same function in new coordinates.

    If the old network saw ``u = x_new * in_gain + in_shift`` (D,) and its output ``o`` relates to
    the new output by ``o_new = o * out_gain + out_shift`` (out_gain scalar or (out,)), returns
    parameters of ``x_new -> o_new``. Used to warm-start children from their parent exactly
    (up to input clipping).
    """
    lay = list(layers(params))
    W0, b0 = lay[0]
    lay[0] = (W0 * in_gain[:, None], b0 + in_shift @ W0)
    Wl, bl = lay[-1]
    lay[-1] = (Wl * out_gain, bl * out_gain + out_shift)
    return from_layers(lay)
