"""Portals (rrf.scene.portals): an environment's direct light sampled through declared window
rectangles converges to Mitsuba's, matches the analytic irradiance of a constant sky through a square
opening, is much less noisy than sphere sampling at 4 samples, and bad declarations are refused in
one line."""
from __future__ import annotations

import json

import numpy as np
import pytest

from rrf.scene.camera import make_camera
from rrf.scene.lights import DEFAULT_ENVIRONMENT_SPP
from rrf.scene.validation import SceneError

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

WINDOW = [[-2.0, 1.0, -0.6], [-2.0, 1.0, 0.6], [-2.0, 2.0, 0.6], [-2.0, 2.0, -0.6]]


@pytest.fixture(scope="module")
def window(data_dir):
    return str(data_dir / "scenes" / "lights" / "window_env.xml")


def _load(mi, path, **kw):
    from rrf.scene.load import load_scene

    if not mi.variant().startswith("llvm"):
        pytest.skip("sampled lights need a vectorised Mitsuba variant")
    return load_scene("xml", str(path), **kw)


def _view(scene, width=32, height=32):
    d = scene.defaults
    return make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, width, height)


def _one_line(exc) -> str:
    msg = str(exc.value)
    assert msg and "\n" not in msg
    return msg


def test_the_window_scene_declares_its_window(mi, window):
    """window_env's sidecar holds its opening; the portal's normal faces the room (+x); [] turns it off."""
    sc = _load(mi, window)
    assert len(sc.portals) == 1
    np.testing.assert_allclose(sc.portals[0].describe(), WINDOW)
    np.testing.assert_allclose(sc.portals[0].normal, [1.0, 0.0, 0.0], atol=1e-12)
    assert sc.portals[0].area == pytest.approx(1.2)
    assert _load(mi, window, portals=[]).portals == ()


@pytest.fixture(scope="module")
def window_reference(mi, window):
    """(scene with portals, scene without, camera, G-buffer view, Mitsuba's 1024-spp direct image)."""
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.reference import render_reference

    a, b = _load(mi, window), _load(mi, window, portals=[])
    cam = _view(a)
    return a, b, cam, trace_gbuffer(a, cam), render_reference(a, cam, 1024, seed=3).direct


def test_portal_direct_converges_to_mitsubas(window_reference):
    """At 64 samples the mean over hit pixels agrees with Mitsuba's direct light within 1 % (measured
    0.5 %, about the 1024-spp reference's own offset: against a 4096-spp one 0.07 %) and the
    per-pixel relMSE is under 0.003 (measured 0.0009, most of it the reference's own noise); two
    portals splitting the window give the same."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import direct_light
    from rrf.scene.portals import declare_portals

    a, _, _, view, ref = window_reference
    hit = view.gbuffer.hit
    a.environment_spp = 64
    ours = direct_light(a, view)
    assert relmse(ours[hit], ref[hit]) < 0.003
    np.testing.assert_allclose(ours[hit].mean(0), ref[hit].mean(0), rtol=0.01)
    halves = [[[-2, 1, -0.6], [-2, 1, 0.1], [-2, 2, 0.1], [-2, 2, -0.6]], [[-2, 1, 0.1], [-2, 1, 0.6], [-2, 2, 0.6], [-2, 2, 0.1]]]
    keep = a.portals
    try:
        a.portals = declare_portals(a, halves, None)
        two = direct_light(a, view)
    finally:
        a.portals, a.environment_spp = keep, DEFAULT_ENVIRONMENT_SPP
    np.testing.assert_allclose(two[hit].mean(0), ref[hit].mean(0), rtol=0.01)
    assert relmse(two[hit], ref[hit]) < 0.003


def test_portals_cut_the_noise_at_4_samples(window_reference):
    """At 4 samples the portal estimator's relMSE against Mitsuba's direct is well under
    a quarter of the sphere-sampled one's (measured 0.0048 against 0.195, 0.024x), and a still view
    renders the same direct image twice."""
    from frames.metrics import relmse
    from rrf.scene.gbuffer import direct_light, trace_gbuffer

    a, b, cam, view, ref = window_reference
    hit = view.gbuffer.hit
    a.environment_spp = b.environment_spp = 4
    try:
        with_p = direct_light(a, view)
        without = direct_light(b, trace_gbuffer(b, cam))
        again = direct_light(a, view)
    finally:
        a.environment_spp = b.environment_spp = DEFAULT_ENVIRONMENT_SPP
    ratio = relmse(with_p[hit], ref[hit]) / relmse(without[hit], ref[hit])
    assert ratio < 0.25, ratio
    np.testing.assert_array_equal(with_p, again)


def _rect(centre, ax, ay, bsdf='<ref id="grey"/>', sid=""):
    """A Mitsuba rectangle spanning centre +- ax +- ay (normal ax x ay) as XML."""
    c, ax, ay = (np.asarray(v, np.float64) for v in (centre, ax, ay))
    n = np.cross(ax, ay)
    n /= np.linalg.norm(n)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = ax, ay, n, c
    vals = " ".join(f"{v:.9g}" for v in m.ravel())
    return f'<shape type="rectangle"{sid}><transform name="to_world"><matrix value="{vals}"/></transform>{bsdf}</shape>'


def _skylight_room(tmp_path, half: float) -> str:
    """A closed 2 x 1 x 2 box (x, z in [-1, 1], y in [0, 1]) under a constant sky of radiance 1,
    opened by a square hole of half side ``half`` in the middle of its ceiling; floor albedo 0.5."""
    a = half
    parts = [_rect([0, 0, 0], [1, 0, 0], [0, 0, -1], '<bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>', ' id="floor"')]
    for s in (-1, 1):  # walls
        parts += [_rect([s, 0.5, 0], [0, 0.5, 0], [0, 0, 1]), _rect([0, 0.5, s], [1, 0, 0], [0, 0.5, 0])]
        w = (1 - a) / 2  # ceiling around the hole: two strips along x, two short pieces along z
        parts += [_rect([0, 1, s * (a + w)], [1, 0, 0], [0, 0, w]), _rect([s * (a + w), 1, 0], [w, 0, 0], [0, 0, a])]
    xml = ('<scene version="3.0.0"><bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.5"/></bsdf>'
           '<emitter type="constant"><rgb name="radiance" value="1"/></emitter>' + "".join(parts) + "</scene>")
    path = tmp_path / "skylight.xml"
    path.write_text(xml)
    boxes = {"camera_box": [[-0.2, 0.4, -0.2], [0.2, 0.6, 0.2]], "target_box": [[-0.2, 0.0, -0.2], [0.2, 0.1, 0.2]],
             "portals": [[[-a, 1, -a], [a, 1, -a], [a, 1, a], [-a, 1, a]]]}
    (tmp_path / "skylight.boxes.json").write_text(json.dumps(boxes))
    return str(path)


def test_constant_sky_through_a_square_matches_the_analytic_integral(mi, tmp_path):
    """The floor's centre, 1 below a square opening of half side 0.25, under a constant sky L = 1:
    irradiance E = 4 L X / sqrt(1 + X^2) atan(X / sqrt(1 + X^2)) with X = 0.25 (the cosine-weighted
    solid angle of the square), radiance 0.5 / pi * E. At 256 samples the portal estimate is within
    0.5 % (only the cosine varies over the square; measured 0.01 %), and the table's density
    integrates to 1 over the directions through the square (a fine grid of rectified angles)."""
    from rrf.scene.gbuffer import direct_light, trace_gbuffer
    from rrf.scene.portal_sampling import direction_pdf, portal_tables

    sc = _load(mi, _skylight_room(tmp_path, 0.25))
    assert len(sc.portals) == 1
    np.testing.assert_allclose(sc.portals[0].normal, [0, -1, 0], atol=1e-12)
    cam = make_camera([0.0, 0.5, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 10.0, 3, 3)
    sc.environment_spp = 256
    view = trace_gbuffer(sc, cam)
    centre = direct_light(sc, view).reshape(-1, 3)[4]
    x = 0.25
    want = 0.5 / np.pi * 4 * x / np.sqrt(1 + x * x) * np.arctan(x / np.sqrt(1 + x * x))
    np.testing.assert_allclose(centre, want, rtol=0.005)
    # the density's integral: sum pdf * solid angle over a 512^2 grid of directions through the square
    import drjit as dr

    g = (np.arange(512) + 0.5) / 512
    a, b = (v.ravel() for v in np.meshgrid(np.arctan((g * 2 - 1) * x), np.arctan((g * 2 - 1) * x), indexing="ij"))
    d = np.stack([np.tan(a), np.ones_like(a), np.tan(b)], 1)  # up, out through the ceiling
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    jac = (d[:, 1] ** 2 + d[:, 0] ** 2) * (d[:, 1] ** 2 + d[:, 2] ** 2) / d[:, 1]
    emitter = sc.mi_scene.emitters()[0]
    n = len(a)
    pdf = direction_pdf(mi, portal_tables(mi, emitter, sc.portals), sc.portals,
                        mi.Point3f(dr.zeros(mi.Float, n), dr.zeros(mi.Float, n), dr.zeros(mi.Float, n)), mi.Vector3f(0, 1, 0),
                        mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, c], np.float32)) for c in range(3))))
    cell = (2 * np.arctan(x) / 512) ** 2
    assert float(np.sum(np.array(pdf, np.float64) * jac) * cell) == pytest.approx(1.0, rel=2e-3)


@pytest.mark.parametrize("portals, words", [
    ([[[0, 0, 0], [1, 0, 0]]], "must be four corners"),
    ([[[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, float("nan"), 0]]], "non-finite corners"),
    ([[[-2, 1, -0.6], [-2, 1, -0.6], [-2, 2, -0.6], [-2, 2, -0.6]]], "zero area"),
    ([[[-2, 1, -0.6], [-2, 1, 0.6], [-2, 2, 0.9], [-2, 2, -0.6]]], "not a rectangle"),
    ([[[-2, 1, -0.6], [-2, 1, 0.6], [-2, 1.5, 0.6], [-2, 1.4, -0.5]]], "not a rectangle"),
    ([[[0, 1, -0.6], [0, 1, 0.6], [0, 2, 0.6], [0, 2, -0.6]]], "does not face the room"),
    ([[[2, 1, -0.6], [2, 1, 0.6], [2, 2, 0.6], [2, 2, -0.6]]], "opens onto no environment"),
    ("window", "must be a list of rectangles"),
])
def test_bad_portals_are_refused_in_one_line(mi, window, portals, words):
    with pytest.raises(SceneError) as e:
        _load(mi, window, portals=portals)
    assert words in _one_line(e) and "scene.portals" in _one_line(e)


def test_a_portal_covering_part_of_the_opening_is_refused(mi, tmp_path):
    """The skylight's square hole with a portal over half of it: rays from inside reach the sky
    outside every portal, so the declaration is refused in one line naming the key (the diffuse hits'
    direct light would leave that half's light out); the whole hole passes, every sky ray through it."""
    from rrf.scene.extent import length_unit
    from rrf.scene.portal_coverage import check_coverage

    path = _skylight_room(tmp_path, 0.25)
    a = 0.25
    with pytest.raises(SceneError) as e:
        _load(mi, path, portals=[[[-a, 1, -a], [0, 1, -a], [0, 1, a], [-a, 1, a]]])
    assert "outside every declared portal" in _one_line(e) and "scene.portals" in _one_line(e)
    sc = _load(mi, path)
    counts = check_coverage(mi, sc.mi_scene, sc.portals, sc.camera_box, length_unit(sc), "skylight")
    assert counts["sky"] > 50 and counts["uncovered"] == 0


def test_rays_through_portals_against_a_loop():
    """through_portals against a per-ray, per-portal loop of the same rule on random rays (the unit
    square at z = 0 and a tilted rectangle), and the plain cases: along the plane, behind the origin."""
    from rrf.scene.portal_coverage import through_portals
    from rrf.scene.portals import Portal

    ps = [Portal(np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])),
          Portal(np.array([2.0, 0, 1]), np.array([0, 0.5, 0.5]), np.array([0.7, 0, 0]), np.array([0, 0.7071, -0.7071]))]
    rng = np.random.default_rng(3)
    o = rng.uniform(-1, 3, (400, 3))
    d = rng.normal(size=(400, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)

    def one(o, d, p, m=0.02):
        den = float(d @ p.normal)
        if abs(den) <= 1e-12:
            return False
        t = float((p.corner - o) @ p.normal) / den
        x = o + t * d - p.corner
        a, b = x @ p.edge_u / (p.edge_u @ p.edge_u), x @ p.edge_v / (p.edge_v @ p.edge_v)
        return t > 0 and -m <= a <= 1 + m and -m <= b <= 1 + m
    want = np.array([any(one(oi, di, p) for p in ps) for oi, di in zip(o, d)])
    np.testing.assert_array_equal(through_portals(o, d, ps), want)
    assert 10 < want.sum() < 390
    o1 = np.array([[0.5, 0.5, 1.0], [0.5, 0.5, 1.0], [0.5, 0.5, 0.0]])
    d1 = np.array([[0, 0, -1.0], [0, 0, 1.0], [1.0, 0, 0]])
    np.testing.assert_array_equal(through_portals(o1, d1, ps[:1]), [True, False, False])


def test_portals_need_an_environment(mi, data_dir):
    with pytest.raises(SceneError) as e:
        _load(mi, data_dir / "scenes" / "lights" / "two_area.xml", portals=[WINDOW])
    assert "needs an environment emitter" in _one_line(e)


def test_a_bad_portal_on_the_command_line_is_refused(tmp_path, window):
    """train_rrf with a zero-area portal: one line on stderr, exit 2, no model written."""
    from tests.rrf.realtime.tiny_runs import run_command

    proc = run_command("train_rrf", "scene=xml", f"scene.path={window}", "scene.portals=[[[0,0,0],[0,0,0],[0,0,0],[0,0,0]]]",
                       cwd=tmp_path)
    assert proc.returncode == 2 and "zero area" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not list(tmp_path.rglob("model.npz"))


@pytest.mark.slow
def test_the_direct_stage_at_192_with_and_without_portals(mi, window):
    """The direct stage of a 192x192 frame of window_env's default view, with its portal and without,
    at direct_spp 1, 4 and 16: interleaved rounds (report.timing), medians of 7 printed for
    docs/results/lights.md (a loaded machine); portals cost at most 3x sphere sampling."""
    import time

    from report.timing import interleaved
    from rrf.scene.gbuffer import direct_light, trace_gbuffer

    scenes = {"portals": _load(mi, window), "sphere": _load(mi, window, portals=[])}
    views = {k: trace_gbuffer(sc, _view(sc, 192, 192)) for k, sc in scenes.items()}

    def task(name, spp):
        def run(_round):
            scenes[name].environment_spp = spp
            t0 = time.perf_counter()
            direct_light(scenes[name], views[name])
            return 1e3 * (time.perf_counter() - t0)
        return run

    for spp in (1, 4, 16):
        ms = interleaved({k: task(k, spp) for k in scenes}, 7)
        med = {k: float(np.median(v)) for k, v in ms.items()}
        print(f"direct_spp={spp}: direct stage at 192x192 with portals {med['portals']:.1f} ms, "
              f"without {med['sphere']:.1f} ms ({med['portals'] / med['sphere']:.2f}x)")
        assert med["portals"] < 3.0 * med["sphere"]
