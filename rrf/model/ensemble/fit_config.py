"""How the adaptive fit of an RRF is configured (:class:`FitConfig`), and the field set that keys a fit."""
from __future__ import annotations

import dataclasses

import numpy as np

from rrf.model import mlp, normalize, partition


#: Smallest share of a sample's luminance a channel's relative weight divides by (FitConfig.relative_channels):
#: a channel below it changes the colour's chromaticity by less than its own relative error times 0.1.
RELATIVE_CHANNEL_MIN = 0.1


OPTIMIZERS = ("lm", "adam")


@dataclasses.dataclass(frozen=True)
class FitConfig:
    """How :func:`fit_rrf` partitions and trains (the stopping rule is in the module docstring).

    Network and optimiser:
      hidden: hidden-layer widths, e.g. (20, 10); or several candidates, e.g. ((6,), (20, 10)),
        tried with the fewest parameters first until one meets the target on every leaf.
      optimizer: "lm" (Levenberg-Marquardt, full batch) or "adam".
      lm_iterations: LM iterations per round; lm_kwargs: further ``train.lm_train`` keywords (``settings``:
        a ``train.LMSettings``, ``chunk``).
      adam_steps, adam_lr, adam_batch: Adam steps per round, learning rate (normalised output
        units), minibatch size (None: full batch).
      relative_floor: 0: every sample weighs alike (MSE in the leaf's output units); > 0: a warm-started
        leaf weighs each sample by 1 / (s^2 + (relative_floor * mean s)^2), s the start network's
        predicted luminance there (a relative error, its denominator free of the sample's own noise).
      relative_channels: with relative_floor > 0, weigh each output channel by its own relative error
        instead, 1 / (s_c^2 + (relative_floor * mean s_c)^2), s_c = max(the start network's channel c,
        RELATIVE_CHANNEL_MIN x its luminance): a dim channel of a saturated colour (green and blue on a
        red wall) is fitted to about the same relative accuracy as the bright one, where a luminance
        weight lets its error set the colour's hue; a channel far below the luminance (an albedo of 0
        in it) weighs as one at that fraction, not as an exact zero that would take over the fit.
    Partitioning:
      error_threshold: a leaf whose rel_l2 exceeds it is split (0.05 = 5 %).
      noise_factor: a leaf whose validation rel_l2 is at most this factor times its noise floor
        (module docstring) is not split either; 0 switches the rule off. > 0 needs ``val_noise_var``
        in :func:`fit_rrf`; a factor below 1 stops only leaves that beat the noise by chance.
      noise_z: > 0: a leaf is also within its noise where err^2 - (noise_factor x floor)^2 is at
        most this many standard errors of err^2 - floor^2 (leaf_errors.excess_se), so a leaf whose
        excess its few samples cannot tell from their spread stops; 0: off.
      min_samples: training samples each child's expanded box must hold for a split (None: the
        network's parameter count).
      max_depth, max_leaves: limits of the kd-tree; None: derived from the data and the machine
        (rrf.model.ensemble.leaf_cap: a memory cap on the leaves, a depth no budgeted tree reaches).
      time_budget_s: no round starts that the fit's measured time per leaf-round projects past this
        many seconds of fitting one network size (the leaves left stop with reason ``time_budget``);
        None: no limit.
      overlap: a leaf trains on its box grown by this fraction of its extent on each side.
      split_rule: where a leaf splits (partition.SPLIT_RULES): "box" (its box's middle) or "samples"
        (the middle of its training samples' bounding box, longest side).
      bounds: root box ((x0, y0, z0), (x1, y1, z1)), world units; None: the bounding box of the
        training positions.
      max_samples_per_leaf: a leaf trains on a seeded random subset of at most this many samples
        (None or 0: all).
      min_val_samples: validation samples a leaf needs for its error to be measured on them (else
        on its held-out samples with holdout_share > 0, or on its training samples).
      holdout_share: this share of the training samples (a seeded draw per sample) trains no leaf;
        a leaf with fewer than min_val_samples validation samples is judged on its held-out ones,
        against its ancestors' noise floor (rrf.model.ensemble.leaf_errors), and one with fewer
        held-out samples too stops (``unjudged``). 0: off (such a leaf is judged on its training
        error against the threshold alone).
      warm_start: children start from their parent's function, exactly reparametrised.
      keep_better: with warm_start, a child whose trained network has a larger error than that
        start keeps the start (guards against overfitting small leaves).
    Normalisation (rrf.model.normalize): output_norm "standardize" or "linear"; rel_floor: floor
      of the input half-extents relative to the data's range; clip: normalised inputs are clipped
      to [-clip, clip].
    seed: root of every random draw (initial weights, minibatches, leaf subsets).
    devices: None (one device), n (the first n JAX devices) or a list of devices: each round's
      leaf training is sharded over them along the leaf axis (rrf.model.sharding); the same fit up
      to float32 rounding, so not part of :meth:`fit_key`.
    memory_bytes: the memory derived caps are computed from (None: what the machine has
      available, rrf.model.ensemble.leaf_cap); a limit of the machine, not part of :meth:`fit_key`.
    """

    hidden: tuple = mlp.DEFAULT_HIDDEN
    optimizer: str = "lm"
    error_threshold: float = 0.05
    noise_factor: float = 0.0
    noise_z: float = 0.0
    min_samples: int | None = None
    max_depth: int | None = 10
    max_leaves: int | None = 256
    time_budget_s: float | None = None
    overlap: float = 0.1
    split_rule: str = "box"
    max_samples_per_leaf: int | None = 8192
    lm_iterations: int = 100
    lm_kwargs: dict = dataclasses.field(default_factory=dict)
    adam_steps: int = 2000
    adam_lr: float = 1e-2
    adam_batch: int | None = None
    relative_floor: float = 0.0
    relative_channels: bool = False
    warm_start: bool = True
    keep_better: bool = True
    bounds: tuple | None = None
    output_norm: str = "standardize"
    rel_floor: float = 1e-3
    clip: float = normalize.DEFAULT_CLIP
    min_val_samples: int = 16
    holdout_share: float = 0.0
    seed: int = 0
    devices: object = None
    memory_bytes: int | None = None

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"unknown optimizer '{self.optimizer}' (lm|adam)")
        if self.split_rule not in partition.SPLIT_RULES:
            raise ValueError(f"unknown split_rule '{self.split_rule}' ({'|'.join(partition.SPLIT_RULES)})")
        if not self.candidates():
            raise ValueError(f"hidden must be a list of widths or of width lists, got {self.hidden!r}")
        if not (np.isfinite(self.noise_factor) and self.noise_factor >= 0):
            raise ValueError(f"noise_factor must be >= 0 (0: off), got {self.noise_factor}")
        if not (np.isfinite(self.noise_z) and self.noise_z >= 0):
            raise ValueError(f"noise_z must be >= 0 (0: off), got {self.noise_z}")
        if not 0.0 <= self.holdout_share < 1.0:
            raise ValueError(f"holdout_share must be in [0, 1) (0: off), got {self.holdout_share}")
        if not (np.isfinite(self.relative_floor) and self.relative_floor >= 0):
            raise ValueError(f"relative_floor must be >= 0 (0: plain MSE), got {self.relative_floor}")
        object.__setattr__(self, "lm_kwargs", dict(self.lm_kwargs or {}))

    def candidates(self) -> list[tuple[int, ...]]:
        """The network sizes as a list of width tuples (in the given order)."""
        h = self.hidden
        if len(h) and np.isscalar(h[0]):
            return [tuple(int(u) for u in h)]
        return [tuple(int(u) for u in c) for c in h]

    def fit_key(self) -> dict:
        """The fields that decide the fitted model (all but ``devices`` and ``memory_bytes``), for cache and resume keys;
        ``relative_floor``, ``relative_channels``, ``time_budget_s``, ``split_rule``, ``holdout_share`` and ``noise_z`` only when set
        away from their first meaning (keys of fits made before they existed stay valid)."""
        unset = {"relative_floor": self.relative_floor == 0.0, "relative_channels": not self.relative_channels,
                 "time_budget_s": self.time_budget_s is None, "split_rule": self.split_rule == "box",
                 "holdout_share": self.holdout_share == 0.0, "noise_z": self.noise_z == 0.0}
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("devices", "memory_bytes") and not unset.get(f.name, False)}
