"""Issue 12: the renderer compiles once per sequence (static shapes), and the B-frames' failed pixels
are re-rendered by the RRF renderer at the B-frame's own state.

A small random model over the Cornell box (8 leaves; position, light, normal, diffuse) on tiny
frames; references are independent: the per-sample gather prediction (``predict_gather``) and a full
render of the same state.
"""
import dataclasses
import logging

import jax
import numpy as np
import pytest

from rrf.model import ensemble, features, partition
from rrf.model.ensemble import grouped
from rrf.realtime import renderer
from rrf.scene import gbuffer as gb
from rrf.scene.load import load_scene
from rrf.scene.motion import apply_state, default_motion, object_pivot, state_at
from tests.paths import DATA_DIR
from tests.random_models import random_rrf

ATT = (("position", 3), ("light", 3), ("normal", 3), ("diffuse", 3))


@pytest.fixture(scope="module")
def setup():
    scene = load_scene("cornell_box")
    model = random_rrf(ATT)
    motion = default_motion(scene, 24, 20, 0.6, 0.4, 0.3)
    pivot = object_pivot(scene, motion.object_id)
    yield scene, model, motion, pivot
    apply_state(scene, state_at(motion, 0.0, pivot))


class _Compiles(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.names = []

    def emit(self, record):
        msg = record.getMessage()
        if msg.startswith("Compiling "):
            self.names.append(msg.split(" with ")[0])


def _indirect_gather(model, g, light):
    """Independent reference: per-sample parameter gather over the hit pixels."""
    X = renderer.pixel_matrix(g, model.attributes, light)
    out = np.zeros((g.hit.size, 3), np.float32)
    out[g.hit.reshape(-1)] = np.asarray(ensemble.predict_gather(model, X))
    return out.reshape(*g.shape, 3)


def test_static_plan_holds_any_assignment():
    for rows, L in ((480, 8), (36864, 50), (7, 300), (1, 1)):
        p = ensemble.static_plan(rows, L)
        assert p.n_tiles % p.chunk == 0
        rng = np.random.default_rng(rows)
        for leaf in (np.zeros(rows, int), rng.integers(0, L, rows), np.arange(rows) % L):
            # the worst case: every leaf holds a partial tile
            src, dst, tl = ensemble.grouping_indices(leaf, L, p.tile, p.n_tiles, rows=np.arange(rows), num_rows=rows)
            assert np.array_equal(np.sort(src[src < rows]), np.arange(rows))
            assert np.array_equal(src[dst], np.arange(rows))


def test_padded_prediction_equals_the_content_dependent_one(setup):
    scene, model, motion, pivot = setup
    st = state_at(motion, 0.3, pivot)
    apply_state(scene, st)
    g = gb.trace_gbuffer(scene, st.camera).gbuffer
    attrs = features.without(model.attributes, "light")
    col = features.slices(model.attributes)["light"].start
    L, C = st.light[None].astype(np.float32), np.ones((1, 3), np.float32)
    Xh = renderer.pixel_matrix(g, attrs)
    leaf_h = np.asarray(partition.lookup(model.tree, Xh[:, :3]))
    old = np.asarray(renderer.predict_from_leaves(model, Xh, leaf_h, L, C, col))
    Xf = renderer.frame_matrix(g, attrs)
    hit = g.hit.reshape(-1)
    new = renderer.predict_frame(model, Xf, np.asarray(partition.lookup(model.tree, Xf[:, :3])), hit, L, C, col)
    np.testing.assert_allclose(new[hit], old, rtol=1e-6, atol=1e-7)
    assert np.all(new[~hit] == 0)
    fr = renderer.render_frame(scene, model, st.camera, st.light[None])
    np.testing.assert_allclose(fr.indirect, _indirect_gather(model, g, st.light), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("overlap", [0.0, 0.1], ids=["unblended", "blended"])
def test_moving_sequence_compiles_only_on_the_first_frame(setup, overlap):
    """Camera, light and object move (a different number of hit pixels and leaves each frame): after
    the first frame nothing compiles, neither the lookup nor the grouped kernel nor anything else;
    with a training overlap the renderer blends leaves (its default), and that compiles nothing
    per frame either (a different number of boundary points and pairs every frame)."""
    scene, model, motion, pivot = setup
    model = dataclasses.replace(model, overlap=overlap)
    handler = _Compiles()
    log = logging.getLogger("jax")
    old_level = log.level
    jax.config.update("jax_log_compiles", True)
    log.addHandler(handler)
    log.setLevel(logging.DEBUG)
    try:
        hits, per_frame = [], []
        for u in np.linspace(0.0, 1.0, 6):
            st = state_at(motion, float(u), pivot)
            apply_state(scene, st)
            before = len(handler.names)
            fr = renderer.render_frame(scene, model, st.camera, st.light[None])
            per_frame.append(handler.names[before:])
            hit = fr.gbuffer.hit.reshape(-1)
            leaf = np.asarray(partition.lookup(model.tree, fr.gbuffer.position.reshape(-1, 3)[hit]))
            hits.append(tuple(np.bincount(leaf, minlength=model.num_leaves)))
        # subset renders (the B-frames' fallback): after the warm-up (one render per bucket), any
        # number of failed pixels, anywhere, compiles nothing
        renderer.warm_up(scene, model, st.camera, st.light[None])
        rng = np.random.default_rng(3)
        for count in (1, 69, 255, 256, 257, 300, 479, 480):
            before = len(handler.names)
            renderer.render_frame(scene, model, st.camera, st.light[None],
                                  pixels=np.sort(rng.choice(480, count, replace=False)))
            per_frame.append(handler.names[before:])
    finally:
        log.removeHandler(handler)
        log.setLevel(old_level)
        jax.config.update("jax_log_compiles", False)
    assert len(set(hits)) == len(hits), hits  # the pixels per leaf changed every frame
    assert all(not c for c in per_frame[1:]), per_frame
    if overlap:  # the frames did blend: boundary pixels differ from the one-leaf prediction
        assert not np.allclose(fr.indirect, renderer.render_frame(scene, model, st.camera, st.light[None], blend=0.0).indirect)
    assert grouped._grouped_kernel._cache_size() >= 1


def test_subset_buckets():
    assert renderer.subset_buckets(480) == (256, 480)
    assert renderer.subset_buckets(36864) == (256, 512, 1024, 2048, 4096, 8192, 16384, 32768, 36864)
    assert renderer.subset_buckets(200) == (200,)
    for total in (200, 480, 36864):
        for n in (1, 255, 256, 257, total):
            b = renderer.subset_bucket(min(n, total), total)
            assert b >= min(n, total) and b in renderer.subset_buckets(total)
            assert b == total or b < 2 * max(n, renderer.SUBSET_MIN_ROWS)


def test_subset_render_runs_on_the_compacted_bucket(setup, monkeypatch):
    """A subset of a 256-row bucket: the lookup and the grouped kernel see 256 rows, not the frame's
    480, and the shaded pixels equal the full render's."""
    scene, model, motion, pivot = setup
    st = state_at(motion, 0.45, pivot)
    apply_state(scene, st)
    full = renderer.render_frame(scene, model, st.camera, st.light[None])
    seen = []
    real = renderer.predict_frame
    monkeypatch.setattr(renderer, "predict_frame", lambda m, X, *a, **k: (seen.append(X.shape[0]), real(m, X, *a, **k))[1])
    pixels = np.sort(np.random.default_rng(5).choice(480, 100, replace=False))
    part = renderer.render_frame(scene, model, st.camera, st.light[None], pixels=pixels)
    assert seen == [256]
    mask = np.zeros(480, bool)
    mask[pixels] = True
    mask = mask.reshape(20, 24)
    np.testing.assert_allclose(part.rgb[mask], full.rgb[mask], rtol=1e-5, atol=1e-6)
    assert np.all(part.rgb[~mask] == 0)


def test_subset_render_equals_the_full_render_there(setup, monkeypatch):
    scene, model, motion, pivot = setup
    st = state_at(motion, 0.55, pivot)
    apply_state(scene, st)
    full = renderer.render_frame(scene, model, st.camera, st.light[None])
    rays = []
    real = gb.trace_surface
    monkeypatch.setattr(gb, "trace_surface", lambda s, o, d: (rays.append(len(o)), real(s, o, d))[1])
    mask = np.zeros((20, 24), bool)
    mask[3:9, 5:17] = True
    mask[0, 0] = mask[19, 23] = True
    part = renderer.render_frame(scene, model, st.camera, st.light[None], pixels=np.flatnonzero(mask))
    assert rays == [int(mask.sum())]
    np.testing.assert_allclose(part.rgb[mask], full.rgb[mask], rtol=1e-5, atol=1e-6)
    assert np.all(part.rgb[~mask] == 0) and not part.gbuffer.hit[~mask].any()


def test_rerender_fallback_at_the_bframe_state(setup):
    from sequence.run import rerender_fallback

    scene, model, motion, pivot = setup
    calls = []
    fb = rerender_fallback(scene, model, motion, pivot, 0.2, 0.6, calls)
    mask = np.zeros((20, 24), bool)
    mask[::3, ::5] = True
    img = fb(mask, 0.25)
    st = state_at(motion, 0.3, pivot)  # 0.2 + 0.25 * (0.6 - 0.2)
    apply_state(scene, st)
    ref = renderer.render_frame(scene, model, st.camera, st.light[None]).rgb
    np.testing.assert_allclose(img[mask], ref[mask], rtol=1e-5, atol=1e-6)
    assert calls[0]["pixels"] == int(mask.sum()) and calls[0]["alpha"] == 0.25


def test_batched_rerender_of_several_bframes_equals_one_by_one(setup):
    """``many``: each B-frame traced at its own state, all rows shaded in one run; every frame's image
    equals its own one-frame re-render (and the full render at its state), only at its mask; the costs
    are positive and every frame is recorded."""
    from sequence.run import rerender_fallback

    scene, model, motion, pivot = setup
    rng = np.random.default_rng(11)
    masks = [rng.random((20, 24)) < f for f in (0.05, 0.3, 0.0001)]
    masks[2][7, 7] = True
    alphas = [0.25, 0.5, 0.75]
    calls = []
    imgs, costs = rerender_fallback(scene, model, motion, pivot, 0.1, 0.7, calls).many(masks, alphas)
    assert len(imgs) == 3 and all(c > 0 for c in costs) and len(calls) == 3
    assert all(c["frames_in_call"] == 3 for c in calls)
    for m, a, img in zip(masks, alphas, imgs):
        one = rerender_fallback(scene, model, motion, pivot, 0.1, 0.7)(m, a)
        np.testing.assert_allclose(img, one, rtol=1e-5, atol=1e-6)
        st = state_at(motion, 0.1 + a * 0.6, pivot)
        apply_state(scene, st)
        ref = renderer.render_frame(scene, model, st.camera, st.light[None]).rgb
        np.testing.assert_allclose(img[m], ref[m], rtol=1e-5, atol=1e-6)
        assert np.all(img[~m] == 0)


def test_subset_render_with_two_lights_equals_the_full_render(setup):
    """A light-attribute model renders a subset under two coloured lights (one input row per pixel and
    light, outputs weighted by the colours) as the full render does."""
    scene, model, motion, pivot = setup
    st = state_at(motion, 0.35, pivot)
    apply_state(scene, st)
    lights = np.array([st.light, st.light + np.array([0.2, -0.1, 0.1])])
    colors = np.array([[1.0, 0.5, 0.2], [0.3, 0.9, 1.2]])
    full = renderer.render_frame(scene, model, st.camera, lights, colors)
    mask = np.zeros((20, 24), bool)
    mask[2:15:2, 3:20:3] = True
    part = renderer.render_frame(scene, model, st.camera, lights, colors, pixels=np.flatnonzero(mask))
    np.testing.assert_allclose(part.indirect[mask], full.indirect[mask], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(part.direct[mask], full.direct[mask], rtol=1e-5, atol=1e-6)
    assert np.abs(full.indirect[mask]).max() > 0


def test_batched_rerender_on_an_xml_scene_with_moved_instances(mi):
    """Held-out check on a user-style XML scene (instanced crates, a two-shape group instance, a
    conductor): two states with one crate moved, each traced at its own state, shaded in one run;
    every subset pixel equals the full render at its state (instanced pixels among them), finite."""

    from rrf.scene.camera import make_camera
    from tests.rrf.scene.test_xml_features import BOXES

    sc = load_scene("xml", str(DATA_DIR / "scenes" / "instances.xml"), **BOXES)
    model = random_rrf(ATT, seed=3)
    cam = make_camera((0.0, 1.0, 1.6), (0.0, 0.2, 0.0), (0.0, 1.0, 0.0), 50.0, 24, 20)
    crates = [sc.object_index("crate-a"), sc.object_index("crate-b")]
    traces, fulls = [], []
    for dz, light in ((0.0, [0.0, 1.5, 0.6]), (0.25, [0.2, 1.4, 0.8])):
        M = np.eye(4)
        M[:3, 3] = [0.0, 0.0, dz]
        sc.set_pose("crate-a", M)
        full = renderer.render_frame(sc, model, cam, [light])
        pix = np.flatnonzero(np.isin(full.gbuffer.object_id, crates).reshape(-1) | (np.arange(480) % 5 == 0))
        traces.append(renderer.trace_subset(sc, model, cam, [light], pixels=pix))
        fulls.append(full)
    sc.set_pose("crate-a", np.eye(4))
    rows, _ = renderer.shade_subsets(model, traces)
    for tr, r, full in zip(traces, rows, fulls):
        img = renderer.subset_image(tr, tr.direct + r).reshape(-1, 3)[tr.pixels]
        assert np.isfinite(img).all() and np.isin(full.gbuffer.object_id.reshape(-1)[tr.pixels], crates).sum() >= 10
        np.testing.assert_allclose(img, full.rgb.reshape(-1, 3)[tr.pixels], rtol=1e-5, atol=1e-6)
    assert not np.array_equal(fulls[0].gbuffer.object_id, fulls[1].gbuffer.object_id)  # the crate did move
