"""Numerical stability at the extremes (issue 6.1): every test feeds an extreme input, checks that
the output is finite and states what else it must be. Numbers measured on this machine (2 CPU
cores, llvm_ad_rgb, JAX CPU) are quoted beside the assertions; run with ``-s`` to print them.

Covered elsewhere, not repeated: huge, off-screen, zero and sub-pixel flows, infinite depth, alpha
1e-7 from 0 and 1, 1x1 and odd frame sizes (test_reproject_interpolate.py, test_reproject_sample.py);
tanh saturation of a network fed 1e30 (test_rrf_ml_train.py); flat leaf normalisation
(test_rrf_ml_features.py).
"""
from __future__ import annotations

import itertools

import jax
import numpy as np
import pytest

from rrf.model import ensemble, features, mlp, normalize, partition

U32 = 2.0 ** -24  # float32 unit roundoff


# ------------------------------------------------------------------------ a small trained RRF
@pytest.fixture(scope="module")
def rrf_setup(mi, tmp_path_factory):
    """Cornell box data at 16x16 pixels, 16 spp, and a 2-leaf RRF with hidden [4] (Adam)."""
    from rrf.scene.training_data import DataSpec, generate_split
    from rrf.realtime.training import choose_attributes, design_matrix
    from rrf.scene.load import load_scene

    scene = load_scene("cornell_box")
    spec = DataSpec(lights={"train": 8, "val": 2, "test": 1}, cameras={"train": 2, "val": 1, "test": 1},
                    width=16, height=16, spp=16, views_per_shard=8, seed=0)
    cache = tmp_path_factory.mktemp("cache")
    tr, va = (generate_split(scene, spec, s, cache, progress=False) for s in ("train", "val"))
    att = choose_attributes(scene, tr)
    model = ensemble.fit_rrf(design_matrix(tr, att), tr.target, design_matrix(va, att), va.target, att,
                             hidden=(4,), optimizer="adam", adam_steps=300, adam_lr=1e-2, max_leaves=2,
                             min_samples=64, max_samples_per_leaf=1024, progress=False)
    return scene, model, att


def _view_data(scene, light, spp=64, seed=11, cam=None):
    """Attributes and indirect reference of the default camera's view (16x16) for one light."""
    from rrf.scene.camera import make_camera
    from rrf.scene.training_data import View, view_samples

    d = scene.defaults
    cam = cam or make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 16, 16)
    return view_samples(scene, View(np.asarray(light, np.float64), cam, 0, 0), spp, seed)


def _rel_mse(p, r):
    return float(np.mean((np.asarray(p, np.float64) - r) ** 2 / (np.asarray(r, np.float64) ** 2 + 0.01)))


def test_light_at_corners_faces_and_outside_the_light_box(rrf_setup):
    """Expectation: finite predictions everywhere; the error at the box's corners and faces is of
    the order of the error at its centre; outside the box it grows with the distance (reported,
    not bounded: the RRF only knows the lights it was trained with), and far away the prediction
    stops changing: the light's position and log distance are clipped to 2 half-extents of the leaf
    box and its direction (to_light) tends to a limit, so a light 1e6 and 1e30 units away give the
    same output to float32 rounding and one 1e3 units away nearly so, all bounded."""
    scene, model, att = rrf_setup
    lo, hi = scene.light_box
    c, h = (lo + hi) / 2, (hi - lo) / 2
    base = scene.light_position.copy()
    lights = {"centre": c}
    lights.update({f"corner{''.join('+' if s > 0 else '-' for s in sg)}": c + np.array(sg) * h
                   for sg in itertools.product((-1, 1), repeat=3)})
    lights.update({f"face{'xyz'[a]}{'+' if s > 0 else '-'}": c + s * h * np.eye(3)[a] for a in range(3) for s in (-1, 1)})
    # outside, along +x (walls at x = +-1): 1.25, 1.5, 1.75 half-extents from the centre
    lights.update({f"out{f:.2f}": c + np.array([f * h[0], 0, 0]) for f in (1.25, 1.5, 1.75)})
    err, noise = {}, {}
    try:
        for name, pos in lights.items():
            s = _view_data(scene, pos)
            pred = np.asarray(ensemble.predict_grouped(model, features.assemble(s, att)))
            assert np.isfinite(pred).all(), name
            err[name] = _rel_mse(pred, s["target"])
            if name in ("centre", "out1.75"):  # reference noise: a second reference, other seed
                noise[name] = _rel_mse(_view_data(scene, pos, seed=12)["target"], s["target"])
        s = _view_data(scene, c, spp=1)
        far = {}
        for dist in (1e3, 1e6, 1e30):
            s["light"][:] = np.float32(c + np.array([dist, dist, -dist]))
            far[dist] = np.asarray(ensemble.predict_grouped(model, features.assemble(s, att)))
    finally:
        scene.set_light(base)
    inside = [v for k, v in err.items() if k.startswith(("corner", "face"))]
    print("\nrelMSE of the indirect prediction vs a 64 spp reference, default camera 16x16:")
    for k, v in err.items():
        print(f"  {k:10s} {v:.4f}  ({v / err['centre']:.2f} x centre)")
    print(f"  reference noise (relMSE between two 64 spp references): centre {noise['centre']:.4f}, "
          f"out1.75 {noise['out1.75']:.4f}")
    assert all(np.isfinite(v) for v in err.values())
    assert max(inside) < 10 * err["centre"] + 0.5, err  # corners/faces: same order as the centre (measured <= 7x)
    np.testing.assert_allclose(far[1e30], far[1e6], rtol=0, atol=1e-6)  # saturated: clipped inputs, limit direction
    np.testing.assert_allclose(far[1e3], far[1e6], rtol=0, atol=5e-3)  # directions within ~1e-3 of the limit
    assert np.isfinite(far[1e30]).all()


def test_float32_accumulation_over_many_lights(rrf_setup):
    """predict_lights sums c_k * Phi(l_k) over K lights in float32. Against a float64 sum of the
    same per-light float32 predictions the error must stay within the recursive-summation bound
    K * u * sum_k |c_k Phi_k| (u = 2^-24); measured it is far below (typical errors grow ~sqrt(K))."""
    scene, model, att = rrf_setup
    rng = np.random.default_rng(0)
    s = _view_data(scene, scene.light_box.mean(0), spp=1)
    Xwo = features.assemble(s, features.without(att, "light"))[::2]
    N = len(Xwo)
    col, derived = features.light_block(att)
    lo, hi = scene.light_box
    print(f"\nfloat32 sum over K lights vs float64 sum of the same terms, {N} pixels:")
    for K in (16, 256, 2048):
        L = (lo + rng.random((K, 3)) * (hi - lo)).astype(np.float32)
        C = rng.random((K, 3)).astype(np.float32)
        got = np.asarray(ensemble.predict_lights(model, Xwo, L, C), np.float64)
        rows, lights = np.repeat(Xwo, K, 0), np.tile(L, (N, 1))
        block = [lights, features.to_light(rows[:, :3], lights)] if derived else [lights]
        Xall = np.concatenate([rows[:, :col], *block, rows[:, col:]], 1)
        phi = np.asarray(ensemble.predict_grouped(model, Xall), np.float64).reshape(N, K, 3)
        terms = phi * C[None].astype(np.float64)
        ref = terms.sum(1)
        scale = np.abs(terms).sum(1)
        rel = np.abs(got - ref) / scale
        print(f"  K={K:5d}: max {rel.max():.2e}, median {np.median(rel):.2e} of sum|terms|; "
              f"bound K*u = {K * U32:.1e}")
        assert np.isfinite(got).all()
        assert rel.max() < K * U32, (K, rel.max())


# ----------------------------------------------------------------------- renderer extremes
def _render_view(scene, model, cam, light):
    from rrf.realtime.renderer import render_frame

    return render_frame(scene, model, cam, np.asarray(light, np.float64)[None])


def test_light_very_close_to_a_surface(rrf_setup):
    """A light eps above a wall point that a pixel centre sees: the direct light is the point-light
    formula I * (rho / pi) / eps^2, finite down to eps = 1e-6 (~7e11); float32 positions limit its
    accuracy (measured against the float64 formula: 1e-6 relative at eps = 0.1, ~2.5 % at eps =
    1e-6); the indirect prediction stays finite (the light input is clipped). At eps = 0 (the light
    on the surface point) the pixel gets 0 direct light, not NaN."""
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer

    scene, model, _ = rrf_setup
    d = scene.defaults
    cam = make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 16, 16)
    g = trace_gbuffer(scene, cam).gbuffer
    i, j = 8, 8
    p, n, rho = (g.position[i, j].astype(np.float64), g.normal[i, j].astype(np.float64), g.diffuse[i, j].astype(np.float64))
    I = np.asarray(scene.light_intensity, np.float64)
    base = scene.light_position.copy()
    rel = {}
    try:
        for eps in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 0.0):
            f = _render_view(scene, model, cam, p + eps * n)
            assert np.isfinite(f.direct).all() and np.isfinite(f.indirect).all(), eps
            if eps > 0:
                exact = I * rho / np.pi / eps**2
                rel[eps] = float(np.max(np.abs(f.direct[i, j] - exact) / exact))
            else:
                np.testing.assert_array_equal(f.direct[i, j], 0.0)
    finally:
        scene.set_light(base)
    print("\ndirect light eps above a surface, float32 render vs float64 formula (relative error):")
    print("  " + ", ".join(f"eps={e:g}: {r:.1e}" for e, r in rel.items()))
    assert rel[1e-1] < 1e-4 and rel[1e-3] < 1e-3 and rel[1e-6] < 0.1, rel


def test_grazing_view_angles(rrf_setup):
    """A camera inside the box skimming the floor (1e-4 above it, and exactly in its plane, 10
    degree field of view): finite G-buffer, unit normals, finite direct and indirect light; the
    floor pixels next to the horizon are seen at cos(view, normal) < 0.01."""
    from rrf.scene.camera import make_camera

    scene, model, _ = rrf_setup
    for y in (-1.0 + 1e-4, -1.0):
        cam = make_camera([0.0, y, 0.9], [0.0, y, -1.0], [0, 1, 0], 10.0, 16, 16)
        f = _render_view(scene, model, cam, scene.defaults.light)
        g = f.gbuffer
        assert np.isfinite(f.direct).all() and np.isfinite(f.indirect).all() and (f.direct >= 0).all()
        hit = g.hit
        assert hit.any()
        for a in (g.position, g.normal, g.view):
            assert np.isfinite(a[hit]).all()
        np.testing.assert_allclose(np.linalg.norm(g.normal[hit], axis=-1), 1.0, atol=1e-5)
        cos = np.abs(np.sum(g.normal * g.view, -1))[hit]
        if y > -1.0:
            floor = np.isclose(g.normal[..., 1], 1.0)[hit]
            assert floor.any() and cos[floor].min() < 0.01, cos[floor].min()


@pytest.mark.parametrize("size", [(1, 1), (9, 1), (7, 5)])
def test_tiny_and_odd_frames_and_an_empty_view(rrf_setup, size):
    """1x1, 9x1 and 7x5 RRF frames have the asked shape and finite values; a camera looking away
    from the room sees only background: depth +inf, direct and indirect exactly 0, no NaN."""
    from rrf.scene.camera import make_camera

    scene, model, _ = rrf_setup
    w, h = size
    d = scene.defaults
    f = _render_view(scene, model, make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, w, h),
                     d.light)
    assert f.direct.shape == f.indirect.shape == (h, w, 3) and f.gbuffer.depth.shape == (h, w)
    assert np.isfinite(f.rgb).all() and f.gbuffer.hit.any()
    away = make_camera([0.0, 0.0, 3.9], [0.0, 0.0, 10.0], [0, 1, 0], 30.0, w, h)
    f = _render_view(scene, model, away, d.light)
    assert not f.gbuffer.hit.any() and np.isposinf(f.gbuffer.depth).all()
    assert (f.direct == 0).all() and (f.indirect == 0).all()


# ------------------------------------------------------------------- partitions and scales
ATT = (("position", 3), ("normal", 3))


def _synthetic(n, seed, pos_fn, scale=1.0):
    rng = np.random.default_rng(seed)
    pos = pos_fn(rng, n)
    nrm = np.tile(np.float32([0, 1, 0]), (n, 1))
    y = 1 + 0.5 * np.sin(3 * pos[:, :1]) * np.cos(2 * pos[:, 2:3])
    X = np.concatenate([pos, nrm], 1).astype(np.float32)
    return X, (scale * np.concatenate([y, 0.8 * y, 0.5 * y], 1)).astype(np.float32)


FIT = dict(hidden=(4,), optimizer="adam", adam_steps=150, adam_lr=2e-2, max_samples_per_leaf=64,
           progress=False, return_report=True)

PARTITION_CASES = {
    # a floor: every position has y = -1 exactly (zero extent along y)
    "flat": lambda r, n: np.stack([r.uniform(-1, 1, n), np.full(n, -1.0), r.uniform(-1, 1, n)], 1),
    # a 1e-6 box at 0.3: ~30 distinct float32 values per axis; leaves ~5e-7 wide
    "tiny": lambda r, n: 0.3 + 1e-6 * r.uniform(0, 1, (n, 3)),
    # all but one sample in one corner: splitting (min_samples=0) makes leaves with 0 and 1 samples
    "nearly_empty": lambda r, n: np.concatenate([r.uniform(-1, -0.99, (n - 1, 3)), [[1.0, 1.0, 1.0]]]),
}


@pytest.mark.parametrize("case", list(PARTITION_CASES))
def test_flat_tiny_and_nearly_empty_partitions(case):
    """Expectation: fitting finishes, normalisation is finite (flat axes use the floor, no 1/0),
    and predictions are finite on the data, anywhere in the root box (including empty leaves)
    and far outside it."""
    X, Y = _synthetic(400, 0, PARTITION_CASES[case])
    Xv, Yv = _synthetic(100, 1, PARTITION_CASES[case])
    m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, error_threshold=1e-9, max_leaves=4, max_depth=2, min_samples=0, **FIT)
    assert m.num_leaves > 1
    for a in (m.in_center, m.in_scale, m.out_mean, m.out_scale, *jax.tree_util.tree_leaves(m.params)):
        assert np.isfinite(np.asarray(a)).all()
    counts = np.bincount(np.asarray(partition.lookup(m.tree, X[:, :3])), minlength=m.num_leaves)
    rng = np.random.default_rng(2)
    rlo, rhi = np.asarray(m.tree.lo[0]), np.asarray(m.tree.hi[0])
    anywhere = np.concatenate([rlo + rng.random((200, 3)) * (rhi - rlo), [[1e30, -1e30, 0.0], [-3e38, 3e38, 3e38]]])
    Xq = np.concatenate([anywhere, np.tile([[0, 1, 0]], (len(anywhere), 1))], 1).astype(np.float32)
    for q in (X, Xv, Xq):
        assert np.isfinite(np.asarray(ensemble.predict_grouped(m, q))).all()
    assert np.isfinite(rep["val_rel_l2"])
    if case == "nearly_empty":
        assert (counts == 0).any() and (counts == 1).any(), counts
    if case == "tiny":
        lo, hi = m.tree.leaf_boxes()
        assert (hi - lo).max(1).min() < 1e-6
    print(f"\n{case}: {m.num_leaves} leaves, samples per leaf {counts.tolist()}, val rel_l2 {rep['val_rel_l2']:.2e}")


def test_unnormalised_inputs_do_not_saturate_tanh():
    """Positions 1e4 units wide and 1e4 away from the origin: per-leaf normalisation maps every
    input into [-2, 2] before the first tanh, so the fit is as good as on unit-scale data (val
    rel_l2 within 10 %; float32 positions at 1e4 keep ~1e-3 of a unit, 1e-7 of the extent). Fed
    raw, the same network's first layer saturates: most |tanh| > 0.999."""
    unit = lambda r, n: r.uniform(-1, 1, (n, 3))  # noqa: E731
    big = lambda r, n: 1e4 + 1e4 * r.uniform(-1, 1, (n, 3))  # noqa: E731
    kw = dict(error_threshold=1e-9, max_leaves=1, **FIT)
    res = {}
    for name, fn in (("unit", unit), ("big", big)):
        X, Y = _synthetic(400, 0, fn)
        Xv, Yv = _synthetic(200, 1, fn)
        if name == "big":  # same targets as the unit data: y depends on the unit coordinates
            Y, Yv = _synthetic(400, 0, unit)[1], _synthetic(200, 1, unit)[1]
        m, rep = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, **kw)
        res[name] = (m, rep["val_rel_l2"], X)
    m, err, X = res["big"]
    x_n = np.asarray(normalize.apply_inputs(X, m.in_center[0], m.in_scale[0], m.clip))
    assert np.abs(x_n).max() <= m.clip
    W0, b0 = (np.asarray(a[0]) for a in mlp.layers(m.params)[0])
    sat_norm = np.mean(np.abs(np.tanh(x_n @ W0 + b0)) > 0.999)
    sat_raw = np.mean(np.abs(np.tanh(X @ W0 + b0)) > 0.999)
    print(f"\nval rel_l2 unit {res['unit'][1]:.4f}, 1e4-scale {err:.4f}; saturated first-layer units: "
          f"normalised {sat_norm:.3f}, raw {sat_raw:.3f}")
    assert np.isfinite(err) and err < 1.1 * res["unit"][1] + 1e-3
    assert sat_norm < 0.05 and sat_raw > 0.5


def test_radiance_up_to_1e4_and_down_to_0():
    """Targets scaled by 1e4 fit exactly as well as unit targets (the output standardisation makes
    the fit scale-free: predictions / 1e4 agree to float32 rounding); all-zero targets give
    finite (~0) predictions and finite errors; a dataset mixing 0 and 1e4 regions stays finite."""
    pos = lambda r, n: r.uniform(-1, 1, (n, 3))  # noqa: E731
    kw = dict(error_threshold=0.02, max_leaves=4, max_depth=2, min_samples=32, **FIT)
    X, Y = _synthetic(400, 0, pos)
    Xv, Yv = _synthetic(200, 1, pos)
    m1, r1 = ensemble.fit_rrf(X, Y, Xv, Yv, ATT, **kw)
    m4, r4 = ensemble.fit_rrf(X, 1e4 * Y, Xv, 1e4 * Yv, ATT, **kw)
    p1 = np.asarray(ensemble.predict_grouped(m1, Xv), np.float64)
    p4 = np.asarray(ensemble.predict_grouped(m4, Xv), np.float64)
    assert np.isfinite(p4).all() and m4.num_leaves == m1.num_leaves
    assert abs(r4["val_rel_l2"] - r1["val_rel_l2"]) < 1e-3 * r1["val_rel_l2"] + 1e-6
    np.testing.assert_allclose(p4 / 1e4, p1, rtol=1e-3, atol=1e-5)
    m0, r0 = ensemble.fit_rrf(X, 0 * Y, Xv, 0 * Yv, ATT, **kw)
    p0 = np.asarray(ensemble.predict_grouped(m0, Xv))
    assert np.isfinite(p0).all() and np.abs(p0).max() < 1e-6 and np.isfinite(r0["val_rel_l2"])
    mixed = np.where(X[:, :1] > 0, 1e4 * Y, 0.0).astype(np.float32)
    mixed_v = np.where(Xv[:, :1] > 0, 1e4 * Yv, 0.0).astype(np.float32)
    mm, rm = ensemble.fit_rrf(X, mixed, Xv, mixed_v, ATT, **kw)
    pm = np.asarray(ensemble.predict_grouped(mm, Xv))
    assert np.isfinite(pm).all() and np.isfinite(rm["val_rel_l2"])
    print(f"\nval rel_l2: unit {r1['val_rel_l2']:.4f}, x1e4 {r4['val_rel_l2']:.4f}, zero-target max |pred| "
          f"{np.abs(p0).max():.1e}, 0/1e4 mix {rm['val_rel_l2']:.4f} ({mm.num_leaves} leaves)")


# -------------------------------------------------------------------------- reprojection
def test_depth_at_the_near_plane_is_scale_free():
    """View depth at the near plane (Z and flow.Z scaled by 2^-100 ~ 8e-31 or 2^-20 ~ 1e-6, or Z = 0):
    the depth test is relative (|zf - zb| < eps2 * max), so B-frames equal those at Z scale 1
    bit for bit (powers of two: exact scaling) and stay finite; Z = 0 is one surface (no fail)."""
    from frames.exr import FrameBuffers
    from reproject.interpolate import interpolate
    from reproject.synthetic import demo_scene

    prev, nxt = demo_scene(16, 24).frames()

    def scaled(fr, s):
        flows = (None if v is None else (v * [1, 1, s]).astype(np.float32) for v in (fr.fwd, fr.bwd))
        return FrameBuffers(fr.rgb, (fr.depth * s).astype(np.float32), *flows)

    ref = interpolate(prev, nxt, 3)
    for s in (2.0 ** -100, 2.0 ** -20):
        got = interpolate(scaled(prev, s), scaled(nxt, s), 3)
        for a, b in zip(got, ref):
            assert np.isfinite(a.rgb).all()
            np.testing.assert_array_equal(a.rgb, b.rgb)
            np.testing.assert_array_equal(a.fail, b.fail)
    for f in interpolate(scaled(prev, 0.0), scaled(nxt, 0.0), 3):
        assert np.isfinite(f.rgb).all()
        assert f.fail_fraction <= max(r.fail_fraction for r in ref)


def test_search_precision_on_wide_frames_float32_vs_float64():
    """A 1 x 8192 frame of a linear ramp moving 0.37 px: the B-frame must be the ramp shifted by
    alpha * 0.37 px. float32 pixel positions just below x = 8192 have a spacing of 2^-11 px, so
    the search and the bilinear lookup lose precision there; the error against the float64
    answer, in pixels, must stay below 4 float32 spacings at 8192 (4 x 2^-10 px; measured 6.7e-4
    px, against 1.3e-6 px for x < 16)."""
    from frames.exr import FrameBuffers
    from reproject.interpolate import reproject_alpha

    w, d, alpha, slope = 8192, 0.37, 0.5, 1e-4
    x = np.arange(w, dtype=np.float64) + 0.5
    ramp = lambda q: np.stack([slope * q, 0.5 + 0 * q, 1.0 - slope * q / 2], -1)[None]  # noqa: E731
    flow = np.zeros((1, w, 3), np.float32)
    flow[..., 0] = d
    prev = FrameBuffers(ramp(x).astype(np.float32), np.full((1, w), 4.0, np.float32), flow, None)
    nxt = FrameBuffers(ramp(x + d).astype(np.float32), np.full((1, w), 4.0, np.float32), None, -flow)
    f = reproject_alpha(prev, nxt, alpha)
    inner = slice(2, w - 2)
    exact = ramp(x + alpha * d)[0, inner, 0]  # float64
    err_px = np.abs(f.rgb[0, inner, 0].astype(np.float64) - exact) / slope
    spacing = np.spacing(np.float32(w))
    print(f"\n1x{w} ramp, shift {alpha * d} px: max position error {err_px.max():.2e} px "
          f"(float32 spacing at x={w}: {spacing:.1e} px; at x<16: {err_px[:16].max():.1e} px)")
    assert np.isfinite(f.rgb).all() and not f.fail[0, inner].any()
    assert err_px.max() < 4 * spacing + 1e-4
