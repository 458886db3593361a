"""Pixel-centre G-buffers, direct light and path-traced references (rrf.scene.gbuffer, rrf.scene.reference),
checked against Mitsuba's own ray casts, BSDF parameters, Fresnel functions and mi.render."""
from __future__ import annotations

import numpy as np
import pytest

from rrf.scene.camera import mitsuba_sensor_dict, primary_rays
from rrf.scene.gbuffer import render_gbuffer
from rrf.scene.reference import render_reference, trace_paths


def _mitsuba_primary_hits(mi, scene, cam):
    """Names of the shapes Mitsuba hits through each pixel centre, using the sensor's own rays."""
    W, H = cam.width, cam.height
    ii, jj = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    film = np.stack([(jj.ravel() + 0.5) / W, (ii.ravel() + 0.5) / H]).astype(np.float32)
    sensor = mi.load_dict(mitsuba_sensor_dict(cam))
    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(*film), mi.Point2f(0.5, 0.5))
    si = scene.mi_scene.ray_intersect(ray)
    names = np.full(W * H, "<background>", dtype=object)
    for sh in scene.mi_scene.shapes():
        names[np.array(si.shape == mi.ShapePtr(sh), bool).ravel()] = sh.id()
    names[~np.array(si.is_valid(), bool).ravel()] = "<background>"
    return names.reshape(H, W), np.array(si.p, np.float64).reshape(3, -1).T.reshape(H, W, 3)


@pytest.fixture(scope="module")
def wide_cornell(scenes, tiny_camera):
    """The Cornell box seen from outside with a wide fov: walls, boxes and real background."""
    sc = scenes("cornell_box")
    cam = tiny_camera(fov=55.0)
    g, direct = render_gbuffer(sc, cam)
    return sc, cam, g, direct


def test_object_ids_match_mitsuba_shapes(mi, wide_cornell):
    sc, cam, g, _ = wide_cornell
    expected, mi_pos = _mitsuba_primary_hits(mi, sc, cam)
    got = np.where(g.object_id >= 0, np.array(sc.object_ids, dtype=object)[np.maximum(g.object_id, 0)], "<background>")
    # Mitsuba's sensor rays start on the near plane, ours at the camera: float32 ties on the edges
    # where two walls meet (two coordinates at +-1, or a crack between them) may go either way.
    bad = got != expected
    assert bad.mean() < 0.03
    on_edge = (np.abs(np.abs(mi_pos[bad]) - 1.0) < 1e-4).sum(-1) >= 2
    assert on_edge.all(), list(zip(got[bad], expected[bad]))
    assert {"floor", "back", "red-wall", "green-wall", "small-box", "large-box"} <= set(got[got == expected].ravel())
    floor = g.object_id == sc.object_index("floor")
    assert floor.sum() > 10
    # the floor's mesh owns the seam strips that close the room from inside (rrf.scene.library):
    # pixel-centre rays through a seam (here, by symmetry, the floor-wall diagonals) hit a strip
    # within STRIP of the floor plane, at a side wall (|x| ~ 1); every other floor hit lies on the plane
    from rrf.scene.library import STRIP

    p = g.position[floor]
    on_plane = np.abs(p[:, 1] + 1.0) < 1e-5
    assert on_plane.mean() > 0.5
    np.testing.assert_allclose(p[~on_plane][:, 1], -1.0, atol=STRIP)
    assert (np.abs(np.abs(p[~on_plane][:, 0]) - 1.0) < STRIP).all()
    n = g.normal[floor]
    np.testing.assert_allclose(n[on_plane], np.broadcast_to([0, 1, 0], n[on_plane].shape), atol=1e-5)
    np.testing.assert_allclose(np.abs(n[~on_plane]), np.broadcast_to([0.5**0.5, 0.5**0.5, 0], n[~on_plane].shape), atol=1e-4)  # 45-degree strips


def test_hits_and_background(wide_cornell):
    sc, cam, g, direct = wide_cornell
    hit = g.object_id >= 0
    assert (~hit).sum() > 20 and hit.sum() > 200
    assert g.hit.dtype == bool and (g.hit == hit).all() and g.shape == (cam.height, cam.width)
    np.testing.assert_allclose(np.linalg.norm(g.normal[hit], axis=-1), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(g.ray_dir, axis=-1), 1.0, atol=1e-5)
    np.testing.assert_allclose(g.view, -g.ray_dir)
    assert np.isposinf(g.depth[~hit]).all() and (g.object_id[~hit] == -1).all()
    assert np.isfinite(g.depth[hit]).all() and (g.depth[hit] > 0).all()
    for a in (g.position, g.normal, g.diffuse, g.specular, direct):
        assert (a[~hit] == 0).all()
    assert (g.roughness[~hit] == 0).all()
    assert g.object_id.dtype == np.int32 and g.depth.dtype == np.float32


def test_diffuse_albedo_equals_bsdf_reflectance(mi, wide_cornell):
    sc, _, g, _ = wide_cornell
    shapes = {sh.id(): sh for sh in sc.mi_scene.shapes()}
    for name in ("red-wall", "green-wall", "back", "floor", "small-box"):
        m = g.object_id == sc.object_index(name)
        assert m.any(), name
        refl = np.array(mi.traverse(shapes[name].bsdf())["reflectance.value"], np.float64).ravel()
        np.testing.assert_allclose(g.diffuse[m], np.broadcast_to(refl, g.diffuse[m].shape), rtol=1e-6, err_msg=name)
        assert (g.specular[m] == 0).all() and (g.roughness[m] == 1).all()


def test_glossy_parameters_cornell_glossy(mi, scenes, tiny_camera):
    sc = scenes("cornell_glossy")
    g, _ = render_gbuffer(sc, tiny_camera(), with_direct=False)
    shapes = {sh.id(): sh for sh in sc.mi_scene.shapes()}
    gold, plastic = g.object_id == sc.object_index("large-box"), g.object_id == sc.object_index("small-box")
    assert gold.sum() > 10 and plastic.sum() > 10
    # Gold rough conductor: alpha 0.2, normal-incidence Fresnel of its complex IOR, no diffuse part.
    p = mi.traverse(shapes["large-box"].bsdf())
    eta, k = (np.array(p[n], np.float64).ravel() for n in ("eta.value", "k.value"))
    f0 = [float(np.array(mi.fresnel_conductor(mi.Float(1.0), mi.Complex2f(mi.Float(e), mi.Float(kk)))).ravel()[0])
          for e, kk in zip(eta, k)]
    np.testing.assert_allclose(g.roughness[gold], float(np.array(p["alpha.value"]).ravel()[0]), rtol=1e-6)
    np.testing.assert_allclose(g.roughness[gold], 0.2, rtol=1e-6)
    np.testing.assert_allclose(g.specular[gold], np.broadcast_to(f0, g.specular[gold].shape), rtol=1e-5)
    assert g.specular[gold][0, 0] > g.specular[gold][0, 2]  # gold is yellow
    np.testing.assert_allclose(g.diffuse[gold], 0.0, atol=1e-6)  # a conductor has no diffuse albedo
    # Rough plastic: alpha 0.12, dielectric Fresnel at normal incidence, diffuse reflectance 0.75.
    p = mi.traverse(shapes["small-box"].bsdf())
    f0 = float(np.array(mi.fresnel(mi.Float(1.0), mi.Float(float(np.array(p["eta"]).ravel()[0])))[0]).ravel()[0])
    np.testing.assert_allclose(g.roughness[plastic], 0.12, rtol=1e-6)
    np.testing.assert_allclose(g.specular[plastic], f0, rtol=1e-5)
    np.testing.assert_allclose(g.diffuse[plastic], 0.75, rtol=1e-6)
    assert list(sc.glossy) == [name in ("large-box", "small-box") for name in sc.object_ids]
    assert not sc.all_diffuse and scenes("cornell_box").all_diffuse


def test_checkerboard_floor_albedo_varies(scenes, tiny_camera):
    sc = scenes("textured_room")
    d = sc.defaults
    g, _ = render_gbuffer(sc, tiny_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov), with_direct=False)
    floor = g.diffuse[g.object_id == sc.object_index("floor")].astype(np.float64)
    assert len(floor) > 30
    colours = np.array([[0.8, 0.78, 0.7], [0.15, 0.2, 0.35]])  # the checkerboard's color0, color1
    dist = np.abs(floor[:, None, :] - colours[None]).max(-1)
    assert (dist.min(1) < 1e-5).all()  # every floor pixel is one of the two colours
    counts = np.bincount(dist.argmin(1), minlength=2)
    assert counts.min() >= 5, counts  # and both occur
    sphere = g.object_id == sc.object_index("sphere")
    np.testing.assert_allclose(g.roughness[sphere], 0.35**2, rtol=1e-5)  # principled: alpha = roughness^2


# ---- direct light and references -------------------------------------------------------------


@pytest.mark.parametrize("name", ["cornell_box", "cornell_glossy"])
def test_direct_image_equals_path_tracer_direct_part(scenes, tiny_camera, name):
    sc = scenes(name)
    cam = tiny_camera(width=32, height=32)
    _, direct = render_gbuffer(sc, cam)
    o, d = primary_rays(cam)
    pt = trace_paths(sc, o, d, spp=1, seed=1, max_depth=2).reshape(direct.shape)  # point light: noise-free
    close = np.isclose(direct, pt, rtol=1e-4, atol=1e-6).all(-1)
    assert (~close).sum() <= max(2, int(0.01 * close.size)), f"{(~close).sum()} of {close.size} pixels differ"
    assert direct.max() > 0.1


def test_direct_light_analytic_on_back_wall(mi, scenes, tiny_camera):
    """Unshadowed diffuse wall: L = rho/pi * I * cos(theta_l) / r^2, for a moved light."""
    sc = scenes("cornell_box")
    old = sc.light_position.copy()
    light = np.array([0.3, 0.5, 0.2])
    try:
        sc.set_light(light)
        cam = tiny_camera(origin=(0.0, 0.6, 3.0), target=(0.0, 0.6, -1.0), fov=12.0)
        g, direct = render_gbuffer(sc, cam)
    finally:
        sc.set_light(old)
    assert (g.object_id == sc.object_index("back")).all()
    shape = next(s for s in sc.mi_scene.shapes() if s.id() == "back")
    rho = np.array(mi.traverse(shape.bsdf())["reflectance.value"], np.float64).ravel()
    p = g.position.reshape(-1, 3).astype(np.float64)
    v = light - p
    r2 = (v * v).sum(1)
    cos = v[:, 2] / np.sqrt(r2)  # wall normal +z
    expected = rho / np.pi * sc.light_intensity * (cos / r2)[:, None]
    np.testing.assert_allclose(direct.reshape(-1, 3), expected, rtol=2e-4)


def test_direct_plus_indirect_equals_full(scenes, tiny_camera):
    sc = scenes("cornell_box")
    cam = tiny_camera()
    ref = render_reference(sc, cam, spp=8, seed=7)
    assert ref.full.shape == ref.direct.shape == ref.indirect.shape == (cam.height, cam.width, 3)
    assert ref.spp == 8 and ref.seconds > 0
    o, d = primary_rays(cam)
    full = trace_paths(sc, o, d, spp=8, seed=7, max_depth=-1).reshape(ref.full.shape)  # separate call
    np.testing.assert_allclose(ref.direct + ref.indirect, full, rtol=1e-5, atol=1e-6)
    # The same seed reproduces the direct part inside the full paths: indirect >= 0 up to rounding.
    assert ref.indirect.min() >= -1e-5 * max(1.0, float(ref.full.max()))
    assert ref.indirect.mean() > 0.01 * ref.full.mean()
    # A different seed gives different noise (the seed is used).
    other = trace_paths(sc, o, d, spp=8, seed=8, max_depth=-1).reshape(ref.full.shape)
    assert np.abs(other - full).max() > 1e-3


def test_trace_paths_progress_counts_spp(scenes, tiny_camera):
    sc = scenes("cornell_box")
    o, d = primary_rays(tiny_camera(width=4, height=3))
    steps = []
    trace_paths(sc, o, d, spp=3, seed=0, max_depth=-1, progress=steps.append)
    assert sum(steps) == 3
    with pytest.raises(ValueError, match="spp"):
        trace_paths(sc, o, d, spp=0, seed=0, max_depth=-1)


def test_pixel_centre_reference_agrees_with_mi_render(mi, scenes, tiny_camera):
    """Mean radiance over interior pixels vs mi.render (box filter), within a few standard errors
    estimated from the per-pixel spread of the difference (a smooth, single-wall view, so pixel
    centre vs pixel area sampling does not bias the mean)."""
    sc = scenes("cornell_box")
    cam = tiny_camera(origin=(0.0, 0.6, 3.0), target=(0.0, 0.6, -1.0), fov=12.0)
    spp = 64
    ref = render_reference(sc, cam, spp=spp, seed=11)
    integ = mi.load_dict({"type": "path", "max_depth": -1, "hide_emitters": False})
    sensor = mi.load_dict(mitsuba_sensor_dict(cam, spp=spp, rfilter="box"))
    img = np.array(mi.render(sc.mi_scene, sensor=sensor, integrator=integ, spp=spp, seed=12345), np.float64)
    assert img.shape == ref.full.shape
    ours = ref.full[1:-1, 1:-1].reshape(-1, 3).astype(np.float64)
    theirs = img[1:-1, 1:-1].reshape(-1, 3)
    diff = ours - theirs
    n = len(diff)
    mean, se = diff.mean(0), diff.std(0, ddof=1) / np.sqrt(n)
    assert (se < 0.03 * theirs.mean(0)).all(), "test has too little power"
    assert (np.abs(mean) < 4.0 * se).all(), f"mean difference {mean} vs standard error {se}"
    # and the luminance-like channel sum
    s = diff.sum(1)
    assert abs(s.mean()) < 4.0 * s.std(ddof=1) / np.sqrt(n)


def test_pixel_subset_traces_only_those_rays(monkeypatch, wide_cornell):
    """trace_gbuffer(pixels=): rays for exactly the given pixels; there the G-buffer and the direct
    light equal the full frame's, elsewhere the pixels are untraced background."""
    from rrf.scene import gbuffer as gb

    sc, cam, g, direct = wide_cornell
    H, W = g.shape
    rng = np.random.default_rng(3)
    pix = np.sort(rng.choice(H * W, size=H * W // 5, replace=False))
    rays = []
    real = gb.trace_surface
    monkeypatch.setattr(gb, "trace_surface", lambda s, o, d: (rays.append(len(o)), real(s, o, d))[1])
    view = gb.trace_gbuffer(sc, cam, pixels=pix)
    part_direct = gb.direct_light(sc, view)
    assert rays == [pix.size]
    sub = np.zeros(H * W, bool)
    sub[pix] = True
    sub = sub.reshape(H, W)
    pg = view.gbuffer
    for name in ("position", "normal", "depth", "view", "ray_dir", "diffuse", "specular", "roughness", "object_id"):
        np.testing.assert_allclose(getattr(pg, name)[sub], getattr(g, name)[sub], rtol=1e-6, atol=1e-6, err_msg=name)
    np.testing.assert_allclose(part_direct[sub], direct[sub], rtol=1e-5, atol=1e-7)
    assert not pg.hit[~sub].any() and np.isinf(pg.depth[~sub]).all() and (part_direct[~sub] == 0).all()
    assert gb.trace_gbuffer(sc, cam, pixels=np.zeros(0, np.int64)).gbuffer.hit.sum() == 0
    o, d = primary_rays(cam, pix)
    o_all, d_all = primary_rays(cam)
    np.testing.assert_allclose(d, d_all[pix], atol=1e-12)


@pytest.mark.parametrize("bad", [[-1], [10**9], [[1, 2]], [0.5]])
def test_pixel_subset_rejects_bad_indices(wide_cornell, bad):
    from rrf.scene.gbuffer import trace_gbuffer

    sc, cam, _, _ = wide_cornell
    with pytest.raises(ValueError, match="pixel"):
        trace_gbuffer(sc, cam, pixels=np.asarray(bad))
