"""The closed-form unshadowed light of polygonal area emitters (rrf.scene.polygon_lights) and the ratio
estimator of their direct light (rrf.scene.lights): the cosine integral against Monte Carlo over the
polygon and against the analytic square, exact direct light where nothing occludes, less noise than
the plain estimator against Mitsuba's direct, the penumbra's extra samples, one-line refusals."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rrf.scene.camera import make_camera

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _llvm(mi):
    if not mi.variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")


def _integral(mi, polys, x, n):
    from rrf.scene.polygon_lights import cosine_integral

    x, n = np.asarray(x, np.float32), np.asarray(n, np.float32)
    return np.asarray(cosine_integral(mi, polys, mi.Point3f(*x.T), mi.Vector3f(*n.T)), np.float64)


def _quad(lo, hi, y):
    """A horizontal rectangle at height ``y`` emitting downwards, wound for that front."""
    from rrf.scene.polygon_lights import Polygons

    c = np.array([[[lo, y, lo], [lo, y, hi], [hi, y, hi], [hi, y, lo]]], np.float64)
    return Polygons(c, np.array([[0.0, -1.0, 0.0]]), np.ones(3))


def test_cosine_integral_against_monte_carlo_and_the_square(mi):
    """Random points and normals around a quad and a triangle, many of them with the polygon cut by
    their horizon or behind its emitting side: the closed form against 200k-sample Monte Carlo over
    the polygon in float64 (relative 1 %, absolute 2e-4: its noise), and under the centre of a
    square against the analytic corner form factor (4 rectangles; 1e-5)."""
    from rrf.scene.polygon_lights import Polygons, cosine_integral_reference

    rng = np.random.default_rng(4)
    quad = _quad(-0.5, 0.5, 1.0)
    tri_c = np.array([[[0.2, 0.8, -0.4], [0.9, 1.1, 0.3], [-0.3, 1.3, 0.5]]])
    front = np.cross(tri_c[0, 1] - tri_c[0, 0], tri_c[0, 2] - tri_c[0, 0])
    tri = Polygons(np.concatenate([tri_c, tri_c[:, :1]], 1), (front / np.linalg.norm(front))[None], np.ones(3))
    x = rng.uniform([-1.5, -0.5, -1.5], [1.5, 1.4, 1.5], (24, 3))
    n = rng.normal(size=(24, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    for polys in (quad, tri):
        ours = _integral(mi, polys, x, n)
        ref = np.array([cosine_integral_reference(polys.corners[0], polys.fronts[0], x[i], n[i], seed=i) for i in range(24)])
        assert (ref > 0).sum() >= 8 and (ref == 0).sum() >= 3  # some lit, some behind or below
        np.testing.assert_allclose(ours, ref, rtol=0.01, atol=2e-4)
    h, a = 0.7, 0.5  # per a x a corner rectangle, C = pi F = A / sqrt(1 + A^2) * atan(A / sqrt(1 + A^2)), A = a / h
    s = (a / h) / math.sqrt(1 + (a / h) ** 2)
    exact = 4 * s * math.atan(s)
    got = _integral(mi, _quad(-a, a, h), [[0, 0, 0]], [[0, 1, 0]])[0]
    assert got == pytest.approx(exact, rel=1e-5)


def test_the_test_scenes_lights_are_polygons(mi, data_dir):
    """two_area's rectangles and cornell_mm's two-triangle luminaire are served, fronts facing the room."""
    from rrf.scene.load import load_scene
    from rrf.scene.polygon_lights import polygons_of

    _llvm(mi)
    light_dir = data_dir / "scenes" / "lights"
    sc = load_scene("xml", str(light_dir / "two_area.xml"))
    ceiling, wall = sorted((polygons_of(mi, e) for e in sc.mi_scene.emitters()), key=lambda p: -p.corners[0, :, 1].mean())
    np.testing.assert_allclose(ceiling.fronts[0], [0, -1, 0], atol=1e-6)
    np.testing.assert_allclose(wall.fronts[0], [-1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(ceiling.corners[0, :, 1], 2.58, atol=1e-6)
    np.testing.assert_allclose(ceiling.radiance, [12, 10, 7])
    box = load_scene("xml", str(light_dir / "cornell_mm.xml"))
    (lum,) = [polygons_of(mi, e) for e in box.mi_scene.emitters()]
    assert lum.corners.shape == (2, 4, 3)
    np.testing.assert_allclose(lum.fronts[:, 1], -1.0, atol=1e-6)


def _open_room(tmp_path, occluder: bool) -> str:
    blocker = ('<shape type="rectangle"><transform name="to_world"><scale value="0.15"/><rotate x="1" angle="90"/>'
               '<translate x="0.1" y="0.5"/></transform><bsdf type="diffuse"/></shape>') if occluder else ""
    xml = f"""<scene version="3.0.0">
    <shape type="rectangle"><transform name="to_world"><scale value="2"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.4, 0.3"/></bsdf></shape>
    <shape type="rectangle"><transform name="to_world"><scale value="0.4"/><rotate x="1" angle="90"/><translate y="1"/></transform>
        <emitter type="area"><rgb name="radiance" value="5, 4, 3"/></emitter></shape>
    {blocker}
</scene>"""
    p = tmp_path / f"open_{int(occluder)}.xml"
    p.write_text(xml)
    return str(p)


def _load_open(tmp_path, occluder: bool):
    from rrf.scene.load import load_scene

    boxes = {"camera_box": [[-1, 0.5, -1], [1, 1.8, 1]], "target_box": [[-1, 0, -1], [1, 0.2, 1]]}
    return load_scene("xml", _open_room(tmp_path, occluder), **boxes)


def test_unoccluded_area_light_is_exact_at_any_sample_count(mi, tmp_path):
    """A floor under a rectangle light, nothing between: every floor pixel's direct light is
    f * L * C in closed form at 1 and 7 samples alike, equal to f * L times Monte Carlo of C
    (0.5 %, its noise), and Mitsuba's direct (512 spp) agrees on the mean within 1 %."""
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.polygon_lights import cosine_integral_reference, polygons_of
    from rrf.scene.reference import render_reference

    _llvm(mi)
    sc = _load_open(tmp_path, occluder=False)
    cam = make_camera((0.0, 1.6, 1.8), (0.0, 0.0, 0.0), (0, 1, 0), 50, 16, 16)
    view = trace_gbuffer(sc, cam)
    hit = view.gbuffer.hit
    assert hit.mean() > 0.9
    sc.direct_spp, sc.penumbra_spp = 1, 0
    one = direct_light(sc, view)
    sc.direct_spp = 7
    seven = direct_light(sc, view)
    np.testing.assert_allclose(one[hit], seven[hit], rtol=2e-5, atol=1e-7)
    (polys,) = [polygons_of(mi, e) for e in sc.mi_scene.emitters()]
    pos = view.gbuffer.position[hit]
    for i in np.linspace(0, len(pos) - 1, 5).astype(int):
        c = cosine_integral_reference(polys.corners[0], polys.fronts[0], pos[i].astype(np.float64), np.array([0, 1.0, 0]))
        np.testing.assert_allclose(one[hit][i], np.array([0.5, 0.4, 0.3]) / np.pi * np.array([5, 4, 3]) * c, rtol=0.005)
    ref = render_reference(sc, cam, 512, seed=1).direct
    np.testing.assert_allclose(one[hit].mean(0), ref[hit].mean(0), rtol=0.01)


def test_ratio_estimator_is_less_noisy_than_plain_against_mitsuba(mi, data_dir, monkeypatch):
    """cornell_mm at 4 samples against Mitsuba's direct (2048 spp; 32x32): the ratio estimator with
    its penumbra samples (16) at <= 0.25x the plain estimator's relMSE (measured 0.09x at 48x48),
    the ratio alone at <= 0.5x (0.31x), means within 1 %; a plain render is the same code with the
    closed form turned off."""
    import rrf.scene.lights as lights
    from frames.metrics import relmse
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.load import load_scene
    from rrf.scene.reference import render_reference

    _llvm(mi)
    sc = load_scene("xml", str(data_dir / "scenes" / "lights" / "cornell_mm.xml"))
    d = sc.defaults
    cam = make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 32, 32)
    view = trace_gbuffer(sc, cam)
    hit = view.gbuffer.hit
    ref = render_reference(sc, cam, 2048, seed=3).direct[hit]
    sc.direct_spp = 4
    err = {}
    for name, pen in (("ratio+penumbra", 16), ("ratio", 0)):
        sc.penumbra_spp = pen
        out = direct_light(sc, view)[hit]
        err[name] = relmse(out, ref)
        np.testing.assert_allclose(out.mean(0), ref.mean(0), rtol=0.01)
    monkeypatch.setattr(lights, "polygons_of", lambda mi_, e: None)
    err["plain"] = relmse(direct_light(sc, view)[hit], ref)
    assert err["ratio+penumbra"] < 0.25 * err["plain"] and err["ratio"] < 0.5 * err["plain"], err


def test_penumbra_samples_go_where_the_first_disagree(mi, tmp_path):
    """With an occluder over part of the floor: pixels whose first samples all saw the light (or none
    did) are unchanged by ``penumbra_spp``; some pixels change, and their values lie between the
    unshadowed closed form and 0."""
    from rrf.scene.gbuffer import direct_light, trace_gbuffer

    _llvm(mi)
    sc, free = _load_open(tmp_path, occluder=True), _load_open(tmp_path, occluder=False)
    cam = make_camera((0.0, 1.6, 1.8), (0.0, 0.0, 0.0), (0, 1, 0), 50, 24, 24)
    view, free_view = trace_gbuffer(sc, cam), trace_gbuffer(free, cam)
    sc.direct_spp, sc.penumbra_spp = 4, 0
    base = direct_light(sc, view)
    sc.penumbra_spp = 16
    more = direct_light(sc, view)
    unshadowed = direct_light(free, free_view)
    floor = view.gbuffer.hit & (np.abs(view.gbuffer.position[..., 1]) < 1e-3)
    changed = floor & (np.abs(more - base).max(-1) > 1e-6)
    lit = floor & (np.abs(base - unshadowed).max(-1) < 1e-6 * np.abs(unshadowed).max())
    assert changed.sum() >= 5 and lit.sum() > changed.sum()
    assert not (changed & lit).any()
    assert np.all(more[changed] <= unshadowed[changed] * (1 + 1e-5)) and np.all(more[changed] >= 0)


def test_sample_counts_are_checked(mi):
    """render.penumbra_spp: an integer >= 0; render.direct_spp and environment_spp: >= 1; else one
    line naming the key. Keys left out take the defaults."""
    from types import SimpleNamespace

    from rrf.realtime.renderer import set_direct_spp
    from rrf.scene.lights import DEFAULT_DIRECT_SPP, DEFAULT_ENVIRONMENT_SPP, DEFAULT_PENUMBRA_SPP

    sc = SimpleNamespace(direct_spp=4, penumbra_spp=16, environment_spp=8)
    set_direct_spp(sc, {"direct_spp": 2, "penumbra_spp": 0, "environment_spp": 3})
    assert (sc.direct_spp, sc.penumbra_spp, sc.environment_spp) == (2, 0, 3)
    set_direct_spp(sc, {})
    assert (sc.direct_spp, sc.penumbra_spp, sc.environment_spp) == (DEFAULT_DIRECT_SPP, DEFAULT_PENUMBRA_SPP,
                                                                    DEFAULT_ENVIRONMENT_SPP)
    for name, low, bads in (("penumbra_spp", 0, (-1, 1.5, True)), ("environment_spp", 1, (0, 2.5, False)),
                            ("direct_spp", 1, (0, -3))):
        for bad in bads:
            with pytest.raises(ValueError) as e:
                set_direct_spp(sc, {name: bad})
            assert f"render.{name} must be an integer >= {low}" in str(e.value) and "\n" not in str(e.value)


def test_all_diffuse_scene_skips_the_bsdf_per_sample_bit_identically(mi, data_dir, monkeypatch):
    """two_area (every BSDF diffuse): the samples without a BSDF evaluation give the general path's
    direct light to the last bit (the ratio cancels the BSDF; a lane no sample saw is 0 in both)."""
    import rrf.scene.lights as lights
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.load import load_scene

    _llvm(mi)
    sc = load_scene("xml", str(data_dir / "scenes" / "lights" / "two_area.xml"))
    assert lights._all_diffuse(mi, sc.mi_scene)
    d = sc.defaults
    view = trace_gbuffer(sc, make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 24, 24))
    fast = direct_light(sc, view)
    monkeypatch.setattr(lights, "_all_diffuse", lambda mi_, s: False)
    np.testing.assert_array_equal(direct_light(sc, view), fast)
    assert np.abs(fast).max() > 0


def test_a_moving_area_light_does_not_recompile(mi, data_dir):
    """two_area with its wall panel declared movable: over six poses the G-buffer and direct light
    stop compiling kernels after the first ones (the panel's transform and polygon corners reach the
    kernels as values; a literal makes every pose compile anew)."""
    import drjit as dr

    from rrf.scene.gbuffer import render_gbuffer
    from rrf.scene.load import load_scene
    from rrf.scene.poses import declare, set_poses

    _llvm(mi)
    sc = load_scene("xml", str(data_dir / "scenes" / "lights" / "two_area.xml"))
    declare(sc, [{"object": "wall_panel", "translation": [[0, -0.5, -0.5], [0, 0.5, 1.0]], "angle": [0, 0]}])
    cam = make_camera((0, 1.2, 2.0), (0, 0.7, -1.0), (0, 1, 0), 60, 16, 16)
    try:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
        hashes = []
        for z in (0.0, 0.1, 0.2, 0.3, 0.4, 0.5):
            set_poses(sc, {"wall_panel": ([0, 0.2, z], 0.0)})
            render_gbuffer(sc, cam)
            hashes.append({k["hash"] for k in dr.kernel_history() if str(k.get("type")).endswith("JIT")})
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        sc.reset_poses()
    fresh = [len(h - set().union(*hashes[:i])) for i, h in enumerate(hashes)]
    # a value compiled into a kernel makes every pose compile anew; a pose may compile one kernel the
    # first time its penumbra holds a count of pixels it had not held (one pixel: a kernel of its own)
    assert hashes[0] and sum(c == 0 for c in fresh[3:]) >= 2, fresh
