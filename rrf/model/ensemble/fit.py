"""The adaptive fit of an RRF: kd-tree partitioning in rounds, one network per leaf.

:func:`fit_rrf`, configured by a :class:`FitConfig`, partitions in rounds (:class:`AdaptiveFit`):
train every new leaf (vmapped), measure each leaf's relative error, split the leaves above the
threshold, repeat.

Leaf error (the stopping rule) is rel_l2 = ||pred - ref|| / ||ref|| over the validation samples
the tree assigns to the leaf (lookup, not the expanded box), or over its training samples when it
holds fewer than ``min_val_samples`` validation samples.

Noise floor (``FitConfig.noise_factor`` > 0, with ``fit_rrf(..., val_noise_var=)``): the validation
targets are Monte Carlo estimates y = s + e with per-sample variance var (estimated from a second
independent trace). Even the exact function s has the expected squared leaf error
sum(var) / sum(y^2) against them, so a leaf's floor is floor = sqrt(sum var / sum y^2) over the same
validation samples (``train.per_leaf_noise_floor``). A leaf with err <= noise_factor * floor stops
splitting: err^2 = floor^2 + bias^2 / sum(y^2) in expectation, so its remaining model error is at
most sqrt(noise_factor^2 - 1) times the noise, which a split cannot measurably reduce. Leaves whose
error is measured on training samples (too few validation samples) have no floor and follow the
threshold alone; with ``FitConfig.holdout_share`` > 0 they are measured on held-out training samples
against their ancestors' floor instead (``leaf_errors``), and stop (``unjudged``) where too few are held out.
With ``FitConfig.noise_z`` > 0 a leaf is also within its noise where its err^2 exceeds
(noise_factor x floor)^2 by at most noise_z standard errors of that excess (``leaf_errors.excess_se``):
a leaf measured on tens of samples is split or fed only where its excess is more than their spread.
"""
from __future__ import annotations

import dataclasses
import time
from functools import partial
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from report.progress import progress as progress_bar
from rrf.model import features, mlp, normalize, partition, sharding, train
from rrf.model.ensemble import leaf_cap, leaf_samples
from rrf.model.ensemble.fit_config import RELATIVE_CHANNEL_MIN, FitConfig
from rrf.model.ensemble.leaf_errors import MEASURES, UNJUDGED, leaf_errors
from rrf.model.ensemble.model import RRFModel


def _take(params, i):
    return jax.tree_util.tree_map(lambda a: np.asarray(a[i]), params)


def _stack(plist):
    return jax.tree_util.tree_map(lambda *a: np.stack(a), *plist)


class AdaptiveFit:
    """One network size's adaptive fit: the per-leaf state between rounds and the round's steps
    (:meth:`train_new_leaves`, :meth:`measure`, :meth:`choose_splits`, :meth:`split`).

    Leaf l's host state: params[l] (one network), norms[l] = (in_center, in_scale, out_mean,
    out_scale); ``to_train`` lists the leaves (re)trained next round, ``parent[l]`` their warm start
    (parent params, parent norms) or None; ``final[l]`` marks a leaf that fails but may not split.
    """

    def __init__(self, X, Y, Xv, Yv, attributes, hidden, size_idx: int, cfg: FitConfig, init_model, Vv=None):
        self.X, self.Y, self.Xv, self.Yv, self.Vv = X, Y, Xv, Yv, Vv
        self.attributes, self.hidden, self.size_idx, self.cfg = attributes, hidden, size_idx, cfg
        self.pos = X[:, :3]
        if init_model is not None:
            self.tree = init_model.tree
            rlo, rhi = np.asarray(self.tree.lo[0], np.float64), np.asarray(self.tree.hi[0], np.float64)
        else:
            if cfg.bounds is None:
                rlo, rhi = self.pos.min(0).astype(np.float64), self.pos.max(0).astype(np.float64)
            else:
                rlo, rhi = np.asarray(cfg.bounds[0], np.float64), np.asarray(cfg.bounds[1], np.float64)
            self.tree = partition.root_tree(rlo, rhi)
        self.pad = 1e-6 * float(np.max(rhi - rlo)) + 1e-12  # box padding, world units
        self.floor = normalize.input_floor(X, attributes, rlo, rhi, cfg.rel_floor)
        self.out_floor = 1e-3 * float(np.std(Y)) + 1e-12
        self.D = X.shape[1]
        self.holdout = held_out(len(X), cfg.seed, cfg.holdout_share)
        self.min_samples = mlp.num_params(self.D, hidden) if cfg.min_samples is None else cfg.min_samples
        C = train.round_up(min(len(X), cfg.max_samples_per_leaf or len(X)))
        self.limits = leaf_cap.leaf_limits(cfg, self.D, hidden, len(X), C, (1 + 2 * cfg.overlap) ** 3)
        self.max_leaves = self.limits["max_leaves"]["value"]
        self.max_depth = self.limits["max_depth"]["value"]
        self.t_start = time.perf_counter()
        root_key = jax.random.fold_in(jax.random.PRNGKey(cfg.seed), size_idx)
        self.k_init, self.k_batch = jax.random.fold_in(root_key, 0), jax.random.fold_in(root_key, 1)
        if init_model is not None:
            m = init_model.to_numpy()
            self.params = [_take(m.params, i) for i in range(m.num_leaves)]
            self.norms = [(m.in_center[i], m.in_scale[i], m.out_mean[i], m.out_scale[i]) for i in range(m.num_leaves)]
            self.to_train, self.parent = [], {}
            self.member_sets = leaf_samples.tree_members(self.tree, self.pos, cfg.overlap, self.pad)
        else:
            self.params, self.norms = [None], [None]
            self.to_train, self.parent = [0], {0: None}
            self.member_sets = [leaf_samples.members_within(self.pos, np.arange(len(X)), rlo, rhi, cfg.overlap,
                                                            self.pad)]
        self.final = np.zeros(len(self.params), bool)
        self.limit = [""] * len(self.params)  # the tree limit that made a failing leaf final, per leaf
        self.child_min: dict[int, int] = {}  # a leaf stopped by min_samples: its smaller child's samples
        self.child_sets: dict[int, np.ndarray] = {}  # training-sample indices of the children of a split
        self.planes: list = []  # (axis, value) of each leaf choose_splits picked, in its order
        self.train_loss = np.full(len(self.params), np.nan)
        self.rounds: list[dict] = []
        self.timings = {"train_s": 0.0, "eval_s": 0.0, "data_s": 0.0}
        self.round, self.reverted = 0, 0

    def trainable(self, idx: np.ndarray) -> np.ndarray:
        """The training-sample indices ``idx`` less the held-out ones (FitConfig.holdout_share)."""
        return idx if self.holdout is None else idx[~self.holdout[idx]]

    def members(self, l: int, lo, hi) -> np.ndarray:
        """Training-sample indices inside the box [lo, hi] (inside leaf l's) expanded by the overlap."""
        return leaf_samples.members_within(self.pos, self.member_sets[l], lo, hi, self.cfg.overlap, self.pad)

    def assemble(self, params=None) -> RRFModel:
        return assemble_model(self.tree, self.params if params is None else params, self.norms, self.attributes,
                         self.hidden, self.cfg.clip, self.cfg.overlap)

    def leaf_errors(self, model) -> dict:
        return leaf_errors(model, self.X, self.Y, self.Xv, self.Yv, self.cfg.min_val_samples, self.Vv, self.holdout)

    def within_noise(self, ev: dict) -> np.ndarray:
        """(L,) bool: the leaf's error is within noise_factor of its noise floor, or with noise_z > 0
        its err^2 exceeds (noise_factor x floor)^2 by at most noise_z standard errors (never with
        the rule off)."""
        f, z = self.cfg.noise_factor, self.cfg.noise_z
        floor = np.where(np.isfinite(ev["floor"]), ev["floor"], 0.0)
        within = ev["err"] <= f * floor
        if z > 0:
            se = np.where(np.isfinite(ev["excess_se"]), ev["excess_se"], 0.0)
            within |= ev["err"] ** 2 <= (f * floor) ** 2 + z * se
        return (f > 0) & np.isfinite(ev["floor"]) & within

    def meets_target(self, ev: dict) -> np.ndarray:
        """(L,) bool: below the error threshold or within the noise."""
        return (ev["err"] <= self.cfg.error_threshold) | self.within_noise(ev)

    # ---- round step 1
    def _leaf_problem(self, l: int, llo, lhi):
        """Normalised training data, norms and warm start (None: a fresh network) of leaf l."""
        cfg, X, Y = self.cfg, self.X, self.Y
        node = int(self.tree.leaf_node[l])
        idx = self.trainable(self.member_sets[l])
        if cfg.max_samples_per_leaf and len(idx) > cfg.max_samples_per_leaf:
            rng = np.random.default_rng([cfg.seed, self.size_idx, node])
            idx = np.sort(rng.choice(idx, cfg.max_samples_per_leaf, replace=False))
        elo, ehi = partition.expand_boxes(llo[l], lhi[l], cfg.overlap, self.pad)
        c, s = normalize.leaf_input_norm(X[idx], elo, ehi, self.floor)
        om, os = normalize.leaf_output_norm(Y[idx], cfg.output_norm, self.out_floor)
        x = np.clip((X[idx] - c) * s, -cfg.clip, cfg.clip).astype(np.float32)
        y = ((Y[idx] - om) / os).astype(np.float32)
        pl = self.parent.get(l)
        init = None
        if cfg.warm_start and pl is not None:
            pc, ps, pm, pos_ = pl[1]
            init = mlp.reparametrize(pl[0], ps / s, (c - pc) * ps, pos_ / os, (pm - om) / os)
        return x, y, (c, s, om, os), init

    def _relative_weights(self, p0, data: train.LeafData, warm: list[int], norms: list) -> np.ndarray:
        """The relative loss's weights (FitConfig.relative_floor) of the warm-started leaves ``warm``
        (rows of ``data``), from their start networks' predictions: one vmapped call and array
        operations over all leaves, means over each leaf's real samples."""
        cfg = self.cfg
        rows = np.asarray(warm)
        om = np.stack([norms[j][2] for j in warm]).astype(np.float64)[:, None, :]  # (k, 1, 3)
        os = np.asarray([norms[j][3] for j in warm], np.float64).reshape(-1, 1, 1)
        start = np.maximum(np.asarray(mlp.apply_stacked(p0, data.X), np.float64)[rows] * os + om, 0.0)  # (k, C, 3)
        n = np.asarray(data.count, np.float64)[rows]
        real = np.arange(start.shape[1])[None, :] < n[:, None]  # (k, C)
        lum = start.mean(-1)
        s_ = lum
        if cfg.relative_channels:  # a channel counts as at least RELATIVE_CHANNEL_MIN of the luminance
            s_ = np.maximum(start, RELATIVE_CHANNEL_MIN * lum[..., None])
        mask = real if s_.ndim == 2 else real[..., None]
        mean_s = np.sum(np.where(mask, s_, 0.0), axis=1, keepdims=True) / n.reshape((-1,) + (1,) * (s_.ndim - 1))
        w = 1.0 / (s_ ** 2 + (cfg.relative_floor * np.maximum(mean_s, 1e-12)) ** 2)
        over = tuple(range(1, s_.ndim))  # a leaf's samples (and channels): w / w.mean() per leaf
        w_mean = np.sum(np.where(mask, w, 0.0), axis=over, keepdims=True) / (
            n.reshape((-1,) + (1,) * (s_.ndim - 1)) * (3 if s_.ndim == 3 else 1))
        W = np.array(data.W)
        if cfg.relative_channels:
            W = np.repeat(W[:, :, None], 3, axis=2)
        W[rows] = np.where(mask, w / w_mean, 0.0).astype(np.float32)
        return W

    def train_new_leaves(self) -> tuple[float, int, list]:
        """Train the leaves of ``to_train`` together (vmapped or sharded); returns (train seconds,
        training samples, their initial networks)."""
        cfg, to_train = self.cfg, self.to_train
        if not to_train:
            return 0.0, 0, []
        t0 = time.perf_counter()
        llo, lhi = self.tree.leaf_boxes()
        problems = [self._leaf_problem(l, llo, lhi) for l in to_train]
        fresh = [j for j, p in enumerate(problems) if p[3] is None]
        if fresh:  # fresh networks of every leaf without a warm start, in one call
            nodes = jnp.asarray([int(self.tree.leaf_node[to_train[j]]) for j in fresh])
            keys = jax.vmap(lambda n: jax.random.fold_in(self.k_init, n))(nodes)
            stacked = jax.tree_util.tree_map(np.asarray, mlp.init_stacked(keys, self.D, self.hidden))
            for i, j in enumerate(fresh):
                problems[j] = problems[j][:3] + (_take(stacked, i),)
        new_norms = [p[2] for p in problems]
        inits = [p[3] for p in problems]
        Lt = train.round_up(len(to_train), minimum=1)
        data = train.pad_leaves([p[0] for p in problems], [p[1] for p in problems], num_leaves=Lt)
        p0 = jax.tree_util.tree_map(jnp.asarray, _stack(inits + [inits[0]] * (Lt - len(to_train))))
        warm = [j for j in range(len(to_train)) if j not in set(fresh)]
        if cfg.relative_floor > 0 and cfg.warm_start and warm:
            data = data._replace(W=self._relative_weights(p0, data, warm, new_norms))
        t1 = time.perf_counter()
        self.timings["data_s"] += t1 - t0
        devices = cfg.devices
        if cfg.optimizer == "lm":
            lm_train = train.lm_train if devices is None else partial(sharding.lm_train, devices=devices)
            st = lm_train(train.lm_init(p0), data, iterations=cfg.lm_iterations, **cfg.lm_kwargs)
        else:
            nodes = np.array([int(self.tree.leaf_node[l]) for l in to_train] + [0] * (Lt - len(to_train)))
            keys = jax.vmap(lambda n: jax.random.fold_in(self.k_batch, n))(jnp.asarray(nodes))
            adam_train = train.adam_train if devices is None else partial(sharding.adam_train, devices=devices)
            st = adam_train(train.adam_init(p0), data, keys, steps=cfg.adam_steps, lr=cfg.adam_lr,
                            batch_size=cfg.adam_batch)
        tl = np.asarray(train.leaf_losses(st.params, data.X, data.Y, data.W))
        pnew = jax.tree_util.tree_map(np.asarray, st.params)
        dt = time.perf_counter() - t1
        self.timings["train_s"] += dt
        for j, l in enumerate(to_train):
            self.params[l] = _take(pnew, j)
            self.norms[l] = new_norms[j]
            self.train_loss[l] = tl[j]
        return dt, int(data.count.sum()), inits

    # ---- round step 2
    def measure(self, inits: list) -> tuple[RRFModel, dict]:
        """The model and its per-leaf errors; with keep_better, warm-started leaves whose start
        has the smaller error are reverted to it first."""
        cfg, to_train = self.cfg, self.to_train
        model = self.assemble()
        t2 = time.perf_counter()
        ev = self.leaf_errors(model)
        warm = [j for j, l in enumerate(to_train) if cfg.warm_start and self.parent.get(l) is not None]
        if warm and cfg.keep_better:
            trial = list(self.params)
            for j in warm:
                trial[to_train[j]] = jax.tree_util.tree_map(np.asarray, inits[j])
            ev_ws = self.leaf_errors(self.assemble(trial))
            revert = [to_train[j] for j in warm if ev_ws["err"][to_train[j]] < ev["err"][to_train[j]]]
            if revert:
                for l in revert:
                    self.params[l] = trial[l]
                model = self.assemble()
                ev = self.leaf_errors(model)
            self.reverted += len(revert)
        self.timings["eval_s"] += time.perf_counter() - t2
        return model, ev

    def record(self, ev: dict, train_s: float, n_samples: int) -> dict:
        """Append and return this round's summary."""
        err, thr = ev["err"], self.cfg.error_threshold
        noisy = self.within_noise(ev)
        rec = {"round": self.round, "num_leaves": self.tree.num_leaves, "trained": len(self.to_train),
               "train_s": train_s, "reverted_total": self.reverted,
               "samples_per_s": n_samples / train_s if train_s > 0 else 0.0,
               "failing": int(((err > thr) & ~noisy).sum()), "within_noise": int(((err > thr) & noisy).sum()),
               "max_err": float(np.nanmax(err)), "val_rel_l2": ev["val_rel_l2"]}
        self.rounds.append(rec)
        return rec

    # ---- round step 3
    def choose_splits(self, ev: dict) -> list[int]:
        """Failing leaves (above the threshold and not within the noise) to split, worst first; a
        failing leaf at max_depth, beyond max_leaves, with a child holding fewer than min_samples
        training samples, or beyond what the time budget admits becomes final, and so does one
        that cannot be judged (``unjudged``: too few validation and held-out samples). The
        children's sample indices are kept for the next round."""
        tree = self.tree
        L = tree.num_leaves
        err = ev["err"]
        failing = ~self.meets_target(ev) & ~self.final
        depths = tree.leaf_depths()
        split_ids = []
        self.child_sets, self.planes = {}, []
        admitted = self.time_admitted(2 * int(failing.sum())) // 2
        for l in np.argsort(-np.where(failing, err, -np.inf), kind="stable"):
            l = int(l)
            if not failing[l]:
                break
            if ev["judged_on"][l] == UNJUDGED:
                self.final[l] = True
                self.limit[l] = "unjudged"
                continue
            if depths[l] >= self.max_depth or L + len(split_ids) >= self.max_leaves:
                self.final[l] = True
                self.limit[l] = "max_depth" if depths[l] >= self.max_depth else "max_leaves"
                continue
            if len(split_ids) >= admitted:
                self.final[l] = True
                self.limit[l] = "time_budget"
                continue
            plane = self.split_plane(l)
            (a_lo, a_hi), (b_lo, b_hi) = partition.child_boxes(tree, l, plane)
            ia, ib = self.members(l, a_lo, a_hi), self.members(l, b_lo, b_hi)
            na, nb = len(self.trainable(ia)), len(self.trainable(ib))
            if na < self.min_samples or nb < self.min_samples:
                self.final[l] = True
                self.limit[l] = "min_samples"
                self.child_min[l] = min(na, nb)
                continue
            split_ids.append(l)
            self.planes.append(plane)
            self.child_sets[l] = ia
            self.child_sets[L + len(split_ids) - 1] = ib
        return split_ids

    def split_plane(self, l: int) -> tuple[int, np.float32]:
        """Where leaf l would split (``cfg.split_rule``): its box's middle, or the middle of the
        bounding box of its training samples inside its box."""
        n = int(self.tree.leaf_node[l])
        lo, hi = np.asarray(self.tree.lo[n]), np.asarray(self.tree.hi[n])
        if self.cfg.split_rule == "box":
            return partition.split_plane(lo, hi)
        return partition.sample_split_plane(lo, hi, self.pos[self.member_sets[l]])

    def per_leaf_round_s(self) -> float:
        """The fit's measured seconds per leaf trained in a round (median over the finished rounds)."""
        per = [r["round_s"] / r["trained"] for r in self.rounds if r.get("round_s") and r["trained"]]
        return float(np.median(per)) if per else 0.0

    def time_admitted(self, trainings: int) -> int:
        """How many of ``trainings`` leaf trainings the time budget still admits."""
        return leaf_cap.time_admits(self.cfg.time_budget_s, time.perf_counter() - self.t_start,
                                    self.per_leaf_round_s(), trainings)

    def split(self, split_ids: list[int]) -> None:
        """Split the leaves; both children of each start from the parent (trained next round)."""
        L = self.tree.num_leaves
        planes = (np.array([p[0] for p in self.planes], np.int64), np.array([p[1] for p in self.planes], np.float32))
        self.tree, origin = partition.split_leaves(self.tree, split_ids, planes if split_ids else None)
        parent = {l: (self.params[l], self.norms[l]) for l in split_ids}
        for j in range(L, self.tree.num_leaves):
            parent[j] = parent[int(origin[j])]
            self.params.append(self.params[int(origin[j])])
            self.norms.append(self.norms[int(origin[j])])
            self.member_sets.append(self.child_sets[j])
        for l in split_ids:
            self.member_sets[l] = self.child_sets[l]
        self.child_sets = {}
        self.parent = parent if self.cfg.warm_start else {k: None for k in parent}
        n_new = self.tree.num_leaves - L
        self.final = np.concatenate([self.final, np.zeros(n_new, bool)])
        self.limit = self.limit + [""] * n_new
        self.train_loss = np.concatenate([self.train_loss, np.full(n_new, np.nan)])
        self.to_train = list(split_ids) + list(range(L, self.tree.num_leaves))
        self.round += 1

    def stop_reasons(self, ev: dict) -> list[str]:
        """Why each leaf of the final tree stopped splitting: ``error_threshold`` (met it), ``noise``
        (within noise_factor of its noise floor), or the tree limit that stopped a leaf still above
        both: ``max_depth``, ``max_leaves``, ``min_samples`` (a child's expanded box held fewer
        training samples), ``time_budget``, ``unjudged`` (too few validation and held-out samples
        to measure it, FitConfig.holdout_share); ``unsplit`` for a failing leaf no limit stopped (not
        expected of a finished fit)."""
        met, noisy = ev["err"] <= self.cfg.error_threshold, self.within_noise(ev)
        return ["error_threshold" if met[l] else "noise" if noisy[l] else (self.limit[l] or "unsplit")
                for l in range(len(self.limit))]

    def limits_record(self, reasons: list[str]) -> dict:
        """The fit's limits with the measured time per leaf-round and why it stopped (leaf_cap.record)."""
        return leaf_cap.record(self.limits, reasons, STOP_REASONS[2:], self.per_leaf_round_s(),
                               time.perf_counter() - self.t_start)

    def starving(self, reasons: list[str]) -> dict:
        """Leaves above the error target that could not split because a child would hold fewer than
        ``min_samples`` training samples (``child_samples``: the smaller child's): more views there
        would let them split."""
        ids = [l for l, r in enumerate(reasons) if r == "min_samples"]
        return {"count": len(ids), "min_samples": int(self.min_samples), "leaf_ids": ids,
                "train_samples": [int(len(self.member_sets[l])) for l in ids],
                "child_samples": [int(self.child_min.get(l, -1)) for l in ids]}

    def report(self, model: RRFModel, ev: dict) -> dict:
        err = ev["err"]
        reasons = self.stop_reasons(ev)
        return {
            "hidden": list(self.hidden), "optimizer": self.cfg.optimizer, "num_leaves": model.num_leaves,
            "num_params": model.num_params, "model_bytes": model.model_bytes, "rounds": self.rounds,
            "passed": bool(np.all(self.meets_target(ev))), "val_rel_l2": ev["val_rel_l2"],
            "val_rel_mse": ev["val_rel_mse"], "train_rel_l2": ev["train_rel_l2"],
            "noise_factor": self.cfg.noise_factor, "leaves_within_noise": int(np.sum(self.within_noise(ev))),
            "leaves_stopped_by": {r: reasons.count(r) for r in STOP_REASONS
                                  if r in reasons or r not in OPTIONAL_REASONS},
            "limits": self.limits_record(reasons), "starving": self.starving(reasons),
            "leaf": {"err": err, "noise_floor": ev["floor"], "within_noise": self.within_noise(ev),
                     "train_loss": self.train_loss, "depth": self.tree.leaf_depths(), "stopped_by": reasons,
                     **({} if self.holdout is None else {"judged_on": [MEASURES[int(j)] for j in ev["judged_on"]]}),
                     **({"excess_se": ev["excess_se"]} if self.cfg.noise_z > 0 else {}),
                     **{f"val_{k}": v for k, v in ev["val"].items()},
                     **{f"train_{k}": v for k, v in ev["train"].items()},
                     **{f"holdout_{k}": v for k, v in (ev["holdout"] or {}).items()}},
            **self.timings, **self.holdout_report(ev, reasons), **self.margin_report(ev, reasons),
        }

    def margin_report(self, ev: dict, reasons: list[str]) -> dict:
        """With noise_z > 0: ``noise_stops_by_margin``, the noise stops above noise_factor x floor
        that only the margin of noise_z standard errors made; nothing without it."""
        if self.cfg.noise_z <= 0:
            return {}
        above = ev["err"] > self.cfg.noise_factor * np.nan_to_num(ev["floor"])
        return {"noise_z": self.cfg.noise_z,
                "noise_stops_by_margin": int(sum(1 for l, r in enumerate(reasons) if r == "noise" and above[l]))}

    def holdout_report(self, ev: dict, reasons: list[str]) -> dict:
        """With a hold-out (FitConfig.holdout_share): its share and samples, how many leaves each
        measure judged (``leaves_judged_on``) and how many of the noise stops each measure made
        (``noise_stops_on``; the leaf's measure is ``leaf.judged_on``); nothing without one."""
        if self.holdout is None:
            return {}
        on = [MEASURES[int(j)] for j in ev["judged_on"]]
        return {"holdout_share": self.cfg.holdout_share, "holdout_samples": int(self.holdout.sum()),
                "leaves_judged_on": {m: on.count(m) for m in MEASURES},
                "noise_stops_on": {m: sum(1 for o, r in zip(on, reasons) if o == m and r == "noise")
                                   for m in ("val", "holdout")}}


# why a leaf of a finished fit stopped splitting (AdaptiveFit.stop_reasons), in report order; the
# optional ones are counted in leaves_stopped_by only where a leaf stopped so
STOP_REASONS = ("error_threshold", "noise", "max_depth", "max_leaves", "min_samples", "time_budget", "unjudged",
                "unsplit")
OPTIONAL_REASONS = ("time_budget", "unjudged", "unsplit")
#: the SeedSequence stream of the hold-out draw (after the fit's seed)
HOLDOUT_STREAM = 35


def held_out(n: int, seed: int, share: float) -> np.ndarray | None:
    """(n,) bool: the training samples no leaf trains on, each drawn with probability ``share``
    from SeedSequence [seed, HOLDOUT_STREAM] (None at share 0). Sample i's draw does not depend on
    n, so samples appended later (data growth) leave the earlier ones' draws as they were."""
    if share <= 0:
        return None
    return np.random.default_rng([int(seed), HOLDOUT_STREAM]).random(int(n)) < share


def _fit_size(X, Y, Xv, Yv, attributes, hidden, size_idx: int, cfg: FitConfig, init_model, on_round,
              progress: bool, Vv=None):
    """Adaptive fit of one network size: rounds of train, measure, split until nothing splits. Each
    round's record gets its wall time ``round_s`` and its parts (``prepare_s``: the leaves' data,
    ``train_s``, ``eval_s``: errors of every leaf, ``split_s``: the choice of splits and the split)."""
    fit = AdaptiveFit(X, Y, Xv, Yv, attributes, hidden, size_idx, cfg, init_model, Vv)
    bar = progress_bar(fit.max_leaves, f"rrf {hidden}", "leaf", progress)
    while True:
        t0, d0 = time.perf_counter(), fit.timings["data_s"]
        train_s, n_samples, inits = fit.train_new_leaves()
        t1 = time.perf_counter()
        model, ev = fit.measure(inits)
        rec = fit.record(ev, train_s, n_samples)
        rec.update(prepare_s=fit.timings["data_s"] - d0, eval_s=time.perf_counter() - t1)
        bar.update_to(min(rec["num_leaves"], fit.max_leaves), round=rec["round"], trained=rec["trained"],
                      failing=rec["failing"], max_err=f"{rec['max_err']:.3f}", val=f"{ev['val_rel_l2']:.3f}",
                      ksamp_s=f"{rec['samples_per_s'] / 1e3:.1f}")
        if on_round is not None:
            on_round(model, {"round": rec["round"], "hidden": hidden, "rounds": list(fit.rounds)})
        t2 = time.perf_counter()
        rec["round_s"] = t2 - t0  # the projection of the time budget uses the rounds so far
        split_ids = fit.choose_splits(ev)
        if split_ids:
            fit.split(split_ids)
        rec["split_s"] = time.perf_counter() - t2
        rec["round_s"] = time.perf_counter() - t0
        if not split_ids:
            break
    bar.close()
    return model, fit.report(model, ev)


def assemble_model(tree, params, norms, attributes, hidden, clip, overlap: float = 0.0) -> RRFModel:
    """The RRFModel pytree of a kd-tree, its leaves' parameters (a list, one pytree per leaf) and norms."""
    c, s, om, os = (np.stack([n[i] for n in norms]).astype(np.float32) for i in range(4))
    return RRFModel(tree, _stack(params), c, s, om, os, tuple(attributes), tuple(hidden), float(clip),
                    float(overlap))


def fit_rrf(X_train, Y_train, X_val, Y_val, attributes, config: FitConfig | None = None, *,
            init_model: RRFModel | None = None, on_round: Callable | None = None, progress: bool = True,
            return_report: bool = False, val_noise_var=None, **options):
    """Fit an RRF by adaptive kd-tree partitioning (see the module docstring and FitConfig).

    X_* (N, D) float32 raw features laid out by ``attributes``; Y_* (N, 3) indirect radiance;
    X_val / Y_val may be None. ``config`` (default FitConfig()) with ``options`` overriding its
    fields by name. Splits leaves whose error exceeds ``error_threshold`` (and, with
    ``noise_factor`` > 0, ``noise_factor`` times the leaf's noise floor) while depth < max_depth,
    leaves < max_leaves and both children hold >= min_samples training samples in their expanded
    boxes. ``val_noise_var`` (N_val, 3): an unbiased estimate of the variance of each validation
    target (e.g. ``rrf.scene.training_data.noise_variance`` of two independent traces). With
    several candidate sizes (``model.grow``), the first whose fit meets the target on every leaf
    (below the threshold or within the noise) is returned, else the one with the lowest validation rel_l2. ``init_model`` resumes at a round
    boundary (e.g. a model saved from ``on_round(model, info)``, called after every round) and
    continues as an uninterrupted run would. Returns RRFModel, or (RRFModel, report dict) with
    return_report.
    """
    cfg = FitConfig() if config is None else config
    if options:
        names = {f.name for f in dataclasses.fields(FitConfig)}
        unknown = sorted(set(options) - names)
        if unknown:
            raise ValueError(f"unknown fit option(s) {', '.join(unknown)}")
        cfg = dataclasses.replace(cfg, **options)
    attributes = features.as_attributes(attributes)
    X = np.ascontiguousarray(X_train, np.float32)
    Y = np.ascontiguousarray(Y_train, np.float32)
    D = features.total_width(attributes)
    if X.ndim != 2 or X.shape[1] != D or Y.shape != (X.shape[0], 3) or X.shape[0] == 0:
        raise ValueError(f"X_train must be (N, {D}) and Y_train (N, 3), got {X.shape}, {Y.shape}")
    Xv = None if X_val is None else np.ascontiguousarray(X_val, np.float32)
    Yv = None if Y_val is None else np.ascontiguousarray(Y_val, np.float32)
    if Xv is not None and (Xv.ndim != 2 or Xv.shape[1] != D or Yv.shape != (Xv.shape[0], 3)):
        raise ValueError(f"X_val must be (N, {D}) and Y_val (N, 3), got {Xv.shape}, {Yv.shape}")
    Vv = None
    if cfg.noise_factor > 0:
        if val_noise_var is None or Yv is None:
            raise ValueError("noise_factor > 0 needs validation data and val_noise_var (set noise_factor=0 to fit without)")
        Vv = np.ascontiguousarray(val_noise_var, np.float64)
        if Vv.shape != Yv.shape:
            raise ValueError(f"val_noise_var must be (N_val, 3) like Y_val {Yv.shape}, got {Vv.shape}")
        if np.any(Vv < 0):
            raise ValueError("val_noise_var has negative variances")
    for name, a in (("X_train", X), ("Y_train", Y), ("X_val", Xv), ("Y_val", Yv), ("val_noise_var", Vv)):
        if a is not None and not np.all(np.isfinite(a)):
            raise ValueError(f"{name} contains non-finite values")
    cands = sorted(cfg.candidates(), key=lambda h: mlp.num_params(D, h))
    start = 0
    if init_model is not None:
        if tuple(init_model.attributes) != attributes:
            raise ValueError("init_model attributes differ from the given attributes")
        if tuple(init_model.hidden) not in cands:
            raise ValueError(f"init_model hidden {init_model.hidden} not among {cands}")
        start = cands.index(tuple(init_model.hidden))
    best = None
    t0 = time.perf_counter()
    for i in range(start, len(cands)):
        model, rep = _fit_size(X, Y, Xv, Yv, attributes, cands[i], i, cfg, init_model if i == start else None,
                               on_round, progress, Vv)
        rep["size_index"] = i
        score = rep["val_rel_l2"] if np.isfinite(rep["val_rel_l2"]) else rep["train_rel_l2"]
        if best is None or score < best[2]:
            best = (model, rep, score)
        if rep["passed"]:
            best = (model, rep, score)
            break
    model, rep, _ = best
    rep["total_s"] = time.perf_counter() - t0
    rep["candidates"] = [list(h) for h in cands]
    return (model, rep) if return_report else model
