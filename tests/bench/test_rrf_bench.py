"""The RRF benchmark (experiments/bench_rrf.py, bench/rrf_run.py, bench/rrf.py) at tiny size: result structure and sanity.

Training is replaced by a small random model (the benchmark's training path is rrf.realtime.from_config's
obtain_model, tested with the pipeline); everything else runs for real on a 16x16 frame.
"""
import json

import jax
import numpy as np
import pytest

from rrf.scene.lights import DEFAULT_DIRECT_SPP, DEFAULT_ENVIRONMENT_SPP

from bench import rrf as bench
from report.ladder import equal_error_fit, time_at_error
from rrf.model import ensemble, mlp, partition
from tests.paths import DATA_DIR

ATT = (("position", 3), ("light", 3), ("normal", 3), ("diffuse", 3))


def _random_model(seed=0, depth=2, hidden=(8, 4), overlap=0.0):
    rng = np.random.default_rng(seed)
    tree = partition.uniform_tree([-1, -1, -1], [1, 1, 1], depth)
    L, D = tree.num_leaves, 12
    params = mlp.init_stacked(jax.random.split(jax.random.PRNGKey(seed), L), D, hidden)
    params = jax.tree_util.tree_map(np.asarray, params)
    f = lambda *s: rng.uniform(*s).astype(np.float32)  # noqa: E731
    return ensemble.RRFModel(tree, params, np.zeros((L, D), np.float32), np.ones((L, D), np.float32),
                             f(0.0, 0.05, (L, 3)), f(0.01, 0.02, (L,)), ATT, hidden, 2.0, overlap)


def _fake_metrics(model):
    return {"scene": "cornell_box", "attributes": [n for n, _ in ATT], "num_partitions": model.num_leaves,
            "num_params": model.num_params, "model_bytes": model.model_bytes, "hidden": list(model.hidden),
            "optimizer": "adam", "datagen_s": 1.0, "datagen_wall_s": 1.0, "train_s": 2.0,
            "val_relmse_indirect": 0.5, "test_relmse_indirect": 0.5, "views": {"train": 12}, "spp": 32,
            "samples": {"train": 100}, "fit_report": {"rounds": [{}]},
            "coverage": {"train": {"layout": "independent", "views": 12, "distinct_lights": 12, "distinct_cameras": 12,
                                   "distinct_fovs": 12, "fov_range": [32.0, 47.0], "samples": 100}}}


def test_time_at_error_interpolates_and_extrapolates():
    rows = [{"spp": s, "relmse": 1.0 / s, "seconds": {"median": 0.1 * s}} for s in (1, 2, 4, 8)]
    mid = time_at_error(rows, 1.0 / 3.0)
    assert mid["how"] == "interpolated" and mid["spp"] == pytest.approx(3.0, rel=1e-6)
    assert mid["seconds"] == pytest.approx(0.3, rel=1e-6)
    assert time_at_error(rows, 1.0 / 32)["spp"] == pytest.approx(32.0)
    assert time_at_error(rows, 2.0)["how"] == "extrapolated below the ladder"
    R, a = 256, 0.8
    ladder = [{"spp": s, "relmse": a * (1 / s + 1 / R), "seconds": {"median": 0.01 + 0.1 * s}} for s in (1, 2, 4, 8)]
    fit = equal_error_fit(ladder, 0.002 + a / R, R)
    assert fit["a"] == pytest.approx(a) and fit["reference_noise"] == pytest.approx(a / R)
    assert fit["spp"] == pytest.approx(a / 0.002) and fit["extrapolated"]
    assert fit["seconds"] == pytest.approx(fit["spp"] * np.median([(0.01 + 0.4) / 4, (0.01 + 0.8) / 8]))
    curve = [{"seconds": 0.0, "val_relmse": 1.0}, {"seconds": 1.0, "val_relmse": 0.5}, {"seconds": 2.0, "val_relmse": 0.1}]
    assert bench.time_to_error(curve, 0.3) == pytest.approx(1.5)
    assert bench.time_to_error(curve, 0.01) is None


def test_optimizer_curves_on_a_tiny_problem():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (600, 12)).astype(np.float32)
    Y = np.stack([np.sin(2 * X[:, 0]), np.cos(X[:, 1]), X[:, 2] ** 2], 1).astype(np.float32) + 1.0
    prob = bench.leaf_problem(X[:400], Y[:400], ATT, depth=1, max_samples_per_leaf=128, hidden=(4,))
    assert prob["tree"].num_leaves == 2 and prob["samples"] <= 256
    for opt, total, chunk in (("adam", 40, 20), ("lm", 2, 1)):
        c = bench.optimizer_curve(prob, X[400:], Y[400:], opt, total, chunk)
        assert c[0]["iterations"] == 0 and c[-1]["iterations"] <= total
        assert all(np.isfinite(r["val_relmse"]) and r["seconds"] >= 0 for r in c)
        assert c[-1]["val_relmse"] < c[0]["val_relmse"]


def test_bench_run_tiny(tmp_path, monkeypatch):
    from hydra import compose, initialize_config_dir

    import bench.rrf_run
    import experiments.bench_rrf as B
    from report.provenance import resolved_config

    model = _random_model(overlap=0.1)  # trained with overlap, as the defaults: the renderer blends leaves
    monkeypatch.setattr(bench.rrf_run, "obtain", lambda cfg_b, scene: (model, _fake_metrics(model), "none", True))
    cfg_dir = str((__import__("pathlib").Path(B.__file__).resolve().parent.parent / "configs"))
    with initialize_config_dir(config_dir=cfg_dir, version_base=None):
        cfg = compose(config_name="bench_rrf", overrides=[
            "preset=debug", "bench.scenes=[cornell_box]", "bench.budgets=[default]", "camera.width=16",
            "camera.height=16", "spp=8", "data.test_lights=1", "data.width=8", "data.height=8", "data.spp=4",
            f"data.cache_dir={tmp_path / 'cache'}", f"bench.user_split.cache_dir={tmp_path / 'refs'}",
            "bench.test_image_size=8", "bench.matmul_size=128",
            "bench.rate_repeats=2", "bench.gather_repeats=1", "bench.spp_ladder=[1,2]", "bench.pt_repeats=1",
            "bench.optim.enabled=false", "render.repeats=2"])
    assert resolved_config(cfg)["bench"]["scenes"] == ["cornell_box"]
    res = B.run_bench(cfg, str(tmp_path / "run"))
    sc = res["scenes"]["cornell_box"]
    for part in ("errors", "rates", "equal_quality", "stages", "training"):
        assert part in sc
    e = sc["errors"]
    for v in (e["samples"]["measured"], e["samples"]["ref_noise_one"], e["images"]["hit_pixels"]["measured"],
              e["images"]["all_pixels"]["ref_noise_one"]):
        assert np.isfinite(v) and v >= 0
    r = sc["rates"]
    for k in ("grouped", "gather"):
        assert r["stage"][k]["gflops"]["median"] > 0
    assert r["matmul"]["gflops"]["median"] > 0 and r["dense_mlp"]["gflops"]["median"] > 0
    assert np.isfinite(r["grouped_over_matmul"]) and r["grouped_over_matmul"] > 0
    q = sc["equal_quality"]
    assert np.isfinite(q["rrf_relmse"]) and q["speedup"] > 0 and len(q["ladder"]) >= 1
    st = sc["stages"]["ms"]
    assert set(st) == {"gbuffer", "direct", "traversal", "rrf", "total"}
    assert all(st[s]["min"] <= st[s]["median"] <= st[s]["max"] for s in st)
    # timed in motion (warm-up excluded), the warmed view beside it
    assert sc["stages"]["motion_frames"] == 3 and st["total"]["n"] == 3
    assert set(sc["stages"]["ms_warmed_view"]) == set(st) and sc["stages"]["ms_warmed_view"]["total"]["n"] == 2
    # leaf blending's cost: the same states rendered without it, the ratio of the medians
    c = sc["blend_cost"]
    assert c["frames"] == 3 and c["blended_ms"]["n"] == 3 and c["unblended_ms"]["n"] == 3
    assert c["ratio"] == pytest.approx(c["blended_ms"]["median"] / c["unblended_ms"]["median"])
    assert c["target"] == 1.3 and c["target_met"] == (c["ratio"] <= 1.3)
    run = tmp_path / "run"
    saved = json.loads((run / "results.json").read_text())
    assert saved["backend"] and saved["versions"]["jax"] and saved["config"]["bench"]["scenes"] == ["cornell_box"]
    report = (run / "report.md").read_text()
    assert "| cornell_box |" in report and "Per-stage timing" in report
    assert "in motion (3 frames)" in report and "one warmed view (2 repeats)" in report
    assert (run / "pareto.png").stat().st_size > 0 and (run / "size_vs_error.png").stat().st_size > 0
    # the user-like split: per-configuration errors of both renderers, the targets' figures, the sheet
    u = sc["user_split"]
    assert u["configs"] == 4 and len(u["per_config"]) == 4 and u["coverage"]["distinct_lights"] == 4
    for k in ("rrf_relmse", "pt_relmse", "rrf_flip", "pt_flip"):
        assert np.isfinite(u[k]["mean"]) and 0 <= u[k]["mean"] <= u[k]["worst"]
    assert u["relmse_target_met"] == (u["rrf_relmse"]["worst"] <= u["pt_relmse"]["worst"])
    noise = [c["reference_noise_est"] for c in u["per_config"]]
    assert all(0 <= n <= c["pt_relmse"] for n, c in zip(noise, u["per_config"]))
    # the configurations' path-traced frames and references (2 each) and the seam figure's two are kept
    assert len(list((tmp_path / "refs").glob("*.npz"))) == 4 * 2 + 2
    import imageio.v3 as iio

    sheet = iio.imread(run / "user_split_cornell_box.png")
    assert sheet.shape == (2 * 16 + 2, 5 * 16 + 4 * 2, 3)  # 2 worst configurations x (RRF | PT | ref | 2 error maps)
    assert "User-like split" in report and "user_split_cornell_box.png" in report
    assert any("user-like split" in line for line in saved["target_summary"])
    assert any("leaf blending" in line and "x vs 1.3x" in line for line in saved["target_summary"])
    assert "12 / 12 / 32-47 / 100" in report  # training coverage beside the sample count


def test_bad_bench_override_is_one_line(capsys):
    from experiments.common import check_overrides

    with pytest.raises(SystemExit) as ex:
        check_overrides("bench_rrf", ["bench.nope=1"])
    assert ex.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err


def test_xml_scene_entries_and_their_one_line_errors(tmp_path):
    from types import SimpleNamespace

    from bench.rrf_run import budget_config, scene_entries, xml_entry

    room = DATA_DIR / "scenes" / "rooms" / "glossy_room.xml"
    e = xml_entry(str(room))
    assert e["name"] == "xml" and e["path"] == str(room) and len(e["light_box"]) == 2 and e["fov_range"] is None
    b = SimpleNamespace(scenes=["cornell_box"], get=lambda k, d=None: [str(room)] if k == "xml_scenes" else d)
    assert [x["name"] for x in scene_entries(b)] == ["cornell_box", "xml"]
    bare = tmp_path / "bare.xml"
    bare.write_text("<scene version='3.0.0'/>")
    for path, words in ((tmp_path / "nope.xml", "no such file"), (bare, "needs its boxes in")):
        with pytest.raises(ValueError, match=words) as ex:
            xml_entry(str(path))
        assert "\n" not in str(ex.value)
    (tmp_path / "bare.boxes.json").write_text('{"light_box": [[0,0,0],[1,1,1]]}')
    with pytest.raises(ValueError, match="lacks camera_box, target_box"):
        xml_entry(str(bare))
    with pytest.raises(ValueError, match="unknown scene"):
        scene_entries(SimpleNamespace(scenes=["nope"], get=lambda k, d=None: d))
    from omegaconf import OmegaConf

    from experiments.bench_schemas import BenchRrfConfig

    c = budget_config(OmegaConf.structured(BenchRrfConfig), "xml", "default", e)
    assert c.scene.path == str(room) and c.scene.camera_box == e["camera_box"] and c.scene.name == "xml"


def test_a_scene_without_a_test_target_says_so():
    # An XML scene has no bench.targets entry (NaN): its test-split line and table cells say "no target",
    # never "NOT met" against NaN.
    from bench.rrf_report import met_word

    nan = float("nan")
    assert met_word(0.004, nan, "met", "NOT met") == "no target"
    assert met_word(0.004, 0.01, "met", "NOT met") == "met"
    assert met_word(0.02, 0.01, "met", "NOT met") == "NOT met"


def test_the_ladder_extends_until_it_brackets_and_the_fit_is_bounded():
    """The spp ladder doubles past its top while the reference keeps 4x its spp; a fit more than 4x
    past the top rung run is marked untrusted; an XML scene with fixed lights is an entry without a
    light box."""
    from bench.rrf_run import _bounded, extended_ladder, xml_entry

    assert extended_ladder([1, 2, 4, 8, 16, 32, 64], 4096) == [1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024]
    assert extended_ladder([1, 2, 4], 16) == [1, 2, 4]
    rows = [{"spp": s, "relmse": 0.1 / s} for s in (1, 2, 4)]
    near = _bounded({"spp": 12.0}, rows, 0.1 / 12, "relmse")
    assert not near["bracketed"] and near["trusted"] and near["extrapolation_factor"] == 3.0
    far = _bounded({"spp": 20.0}, rows, 0.1 / 20, "relmse")
    assert not far["trusted"]
    assert _bounded({"spp": 3.0}, rows, 0.03, "relmse")["bracketed"]
    e = xml_entry(str(DATA_DIR / "scenes" / "lights" / "cornell_mm.xml"))
    assert e["light_box"] is None and e["camera_box"] is not None


def test_direct_noise_falls_with_direct_spp():
    """bench_rrf's direct-light noise of a scene with an area light: more shadow samples per pixel,
    less relMSE against Mitsuba's direct (64x64-pixel averages: 1 spp ~0.01, 16 spp ~2e-4), the
    scene's own direct_spp put back."""
    from rrf.scene.backend import init_mitsuba, mitsuba_module
    from rrf.scene.camera import make_camera
    from rrf.scene.load import load_scene
    from rrf.scene.reference import render_reference
    from rrf.scene.training_data import View

    init_mitsuba()
    if not mitsuba_module().variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    sc = load_scene("xml", str(DATA_DIR / "scenes" / "lights" / "cornell_mm.xml"))
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 39.0, 24, 24)
    ref = render_reference(sc, cam, 512, seed=9)
    rows = bench.direct_noise(sc, [View(sc.light_position, cam, 0, 0)], [(None, ref)], [1, 16])
    assert [r["direct_spp"] for r in rows] == [1, 16] and sc.direct_spp == DEFAULT_DIRECT_SPP
    assert rows[1]["relmse_mean"] < 0.3 * rows[0]["relmse_mean"] and rows[1]["direct_ms"]["median"] > 0


def test_direct_noise_measures_a_portal_scene_both_ways():
    """A scene with portals (window_env's sidecar): each row holds the portal estimator's figures and
    the same keys ending ``_no_portals`` (sphere sampling on the same configurations), the portals
    put back; at 4 samples through the window the noise is well below sphere sampling's (measured
    0.02x-0.05x on the user-like split)."""
    from rrf.scene.backend import init_mitsuba, mitsuba_module
    from rrf.scene.camera import make_camera
    from rrf.scene.load import load_scene
    from rrf.scene.reference import render_reference
    from rrf.scene.training_data import View

    init_mitsuba()
    if not mitsuba_module().variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    sc = load_scene("xml", str(DATA_DIR / "scenes" / "lights" / "window_env.xml"))
    portals = sc.portals
    assert portals
    d = sc.defaults
    cam = make_camera(d.camera_origin, d.camera_target, d.camera_up, d.camera_fov, 24, 24)
    ref = render_reference(sc, cam, 512, seed=9)
    rows = bench.direct_noise(sc, [View(sc.light_position, cam, 0, 0)], [(None, ref)], [4])
    assert sc.portals is portals and sc.environment_spp == DEFAULT_ENVIRONMENT_SPP
    r = rows[0]
    assert r["relmse_mean"] < 0.25 * r["relmse_mean_no_portals"] and r["direct_ms_no_portals"]["median"] > 0


def test_the_command_lines_portals_reach_an_xml_entry():
    """bench_rrf's ``scene.portals``: [] turns an XML scene's sidecar portals off, None keeps them,
    a built-in entry is left as it is."""
    from bench.rrf_run import entry_scene, with_portals, xml_entry
    from rrf.scene.backend import init_mitsuba, mitsuba_module

    e = xml_entry(str(DATA_DIR / "scenes" / "lights" / "window_env.xml"))
    assert with_portals(e, None) is e and with_portals({"name": "cornell_box"}, []) == {"name": "cornell_box"}
    init_mitsuba()
    if not mitsuba_module().variant().startswith("llvm"):
        pytest.skip("fixed lights need a vectorised Mitsuba variant")
    assert entry_scene(with_portals(e, [])).portals == () and len(entry_scene(e).portals) == 1


def _ranges():
    from rrf.scene.poses import MovableRange

    return {"a": MovableRange("a", np.array([[0.0, -0.5, -0.5], [0.0, 0.5, 1.0]]), np.array([0.0, 0.0]), np.zeros(3)),
            "b": MovableRange("b", np.array([[-1.0, 0.0, 2.0], [1.0, 0.0, 3.0]]), np.array([-30.0, 45.0]), np.ones(3))}


def test_user_like_poses_are_inside_their_ranges_and_follow_the_seed():
    """bench.user_poses.draw_poses on a synthetic declaration: every pose inside its range (a
    zero-width axis stays at its value), spread over it, the same for the same seed, other for another,
    none for a scene without movable objects."""
    from types import SimpleNamespace

    from bench.user_poses import draw_poses, pose_record

    scene = SimpleNamespace(movable=_ranges())
    poses = draw_poses(scene, 400, seed=3)
    assert len(poses) == 400 and all(set(p) == {"a", "b"} for p in poses)
    for oid, r in scene.movable.items():
        t = np.array([p[oid][0] for p in poses])
        a = np.array([p[oid][1] for p in poses])
        assert (t >= r.translation[0]).all() and (t <= r.translation[1]).all()
        assert (a >= r.angle[0]).all() and (a <= r.angle[1]).all()
        width = r.translation[1] - r.translation[0]
        spread = t.max(0) - t.min(0)
        assert np.allclose(spread[width == 0], 0.0) and (spread[width > 0] > 0.9 * width[width > 0]).all()
    again = draw_poses(scene, 400, seed=3)
    assert all(np.array_equal(p[o][0], q[o][0]) and p[o][1] == q[o][1] for p, q in zip(poses, again) for o in p)
    other = draw_poses(scene, 400, seed=4)
    assert not np.array_equal(poses[0]["b"][0], other[0]["b"][0])
    assert draw_poses(SimpleNamespace(movable={}), 3, seed=3) == [{}, {}, {}]
    rec = pose_record(poses[0])
    assert json.loads(json.dumps(rec)) == rec and set(rec["b"]) == {"translation", "angle"}


MOVABLE_PANEL = [{"object": "wall_panel", "translation": [[0, -0.5, -0.5], [0, 0.5, 1.0]], "angle": [0, 0]}]


def _two_area(movable):
    from bench.rrf_run import entry_scene, with_movable, xml_entry

    return entry_scene(with_movable(xml_entry(str(DATA_DIR / "scenes" / "lights" / "two_area.xml")), movable, {}))


def test_reference_and_rrf_frame_of_a_configuration_see_its_pose(monkeypatch):
    """Each user-like configuration's reference, path-traced and RRF frames are made with the scene
    at that configuration's pose: the G-buffer traced inside each (object id and depth) is the same
    for all three, it is the G-buffer of the object moved there directly, it differs between two
    poses at pixels the wall panel covers, and the scene is at rest afterwards."""
    from types import SimpleNamespace

    import rrf.realtime.renderer as renderer
    import rrf.scene.reference_cache as reference_cache
    from rrf.scene import poses as posing
    from rrf.scene.camera import make_camera
    from rrf.scene.gbuffer import trace_gbuffer
    from rrf.scene.training_data import View

    scene = _two_area(MOVABLE_PANEL)
    assert set(posing.movable(scene)) == {"wall_panel"}
    cam = make_camera((0.0, 1.5, -1.2), (1.98, 1.5, -1.2), (0.0, 1.0, 0.0), 70.0, 16, 16)  # facing the panel
    poses = [{"wall_panel": (np.array([0.0, 0.5, 1.0]), 0.0)}, {"wall_panel": (np.array([0.0, -0.5, -0.5]), 0.0)}]
    seen = {"reference": [], "rrf": []}

    def state():
        g = trace_gbuffer(scene, cam).gbuffer
        return np.asarray(g.object_id).copy(), np.asarray(g.depth).copy()

    def fake_reference(sc, camera, spp, seed, cache_dir):
        seen["reference"].append(state())
        img = np.full((camera.height, camera.width, 3), 0.1, np.float32)
        return SimpleNamespace(indirect=img, direct=img, full=2 * img, spp=spp, seconds=0.0), False

    def fake_frame(sc, model, camera, lights, colors=None):
        seen["rrf"].append(state())
        img = np.full((camera.height, camera.width, 3), 0.1, np.float32)
        return SimpleNamespace(indirect=img, direct=img, gbuffer=SimpleNamespace(hit=np.ones(img.shape[:2], bool)),
                               times_ms={"total": 1.0})

    monkeypatch.setattr(reference_cache, "cached_reference", fake_reference)
    monkeypatch.setattr(renderer, "render_frame", fake_frame)
    views = [View(scene.light_position, cam, 0, 0)] * 2
    frames = bench.user_split_frames(scene, views, 4, 16, (1, 2), poses=poses)
    rec, _ = bench.user_split_errors(scene, None, views, frames, poses)
    assert np.allclose(scene.poses, np.eye(4))  # put back
    panel = scene.object_index("wall_panel")
    direct = []
    for p in poses:
        posing.set_poses(scene, p)
        direct.append(state())
        posing.rest(scene)
    for k in range(2):
        pt_state, ref_state, rrf_state = seen["reference"][2 * k], seen["reference"][2 * k + 1], seen["rrf"][k]
        for s in (pt_state, ref_state, rrf_state):
            assert np.array_equal(s[0], direct[k][0]) and np.allclose(s[1], direct[k][1])
        assert rec["per_config"][k]["poses"]["wall_panel"]["translation"] == poses[k]["wall_panel"][0].tolist()
    covered = (direct[0][0] == panel) | (direct[1][0] == panel)
    assert covered.any() and (direct[0][0][covered] != direct[1][0][covered]).any()


def test_a_scene_without_movable_objects_keeps_its_configurations():
    """Without movable objects the user-like split is what it was: no poses, no scene.movable beyond
    the default, and its lights and cameras bit-identical to those of the same scene with a declared
    movable object (the poses come from a stream of their own)."""
    from omegaconf import OmegaConf

    from bench.rrf_run import budget_config, with_movable, xml_entry
    from bench.user_poses import draw_poses
    from experiments.bench_schemas import BenchRrfConfig
    from rrf.scene.training_data import user_views

    static, moving = _two_area(None), _two_area(MOVABLE_PANEL)
    assert not static.movable and draw_poses(static, 4, 5) == [{}] * 4
    a = user_views(static, 4, 16, 16, 0, (50, 70))
    b = user_views(moving, 4, 16, 16, 0, (50, 70))
    for u, v in zip(a, b):
        assert np.array_equal(u.light, v.light) and np.array_equal(u.camera.origin, v.camera.origin)
        assert np.array_equal(u.camera.target, v.camera.target) and u.camera.fov == v.camera.fov
    cfg = OmegaConf.structured(BenchRrfConfig)
    e = xml_entry(str(DATA_DIR / "scenes" / "lights" / "two_area.xml"))
    assert budget_config(cfg, "xml", "default", with_movable(e, None, {})).scene == budget_config(cfg, "xml", "default", e).scene
    over = with_movable(e, None, {"two_area": MOVABLE_PANEL, "other": []})
    assert over["movable"] == MOVABLE_PANEL and with_movable(e, MOVABLE_PANEL, {"two_area": []})["movable"] == []
    assert budget_config(cfg, "xml", "default", over).scene.movable[0].object == "wall_panel"


def test_user_split_draws_every_movable_point_light_in_its_box(mi):
    """bench_rrf on a scene with several point lights: the entry carries the command line's
    ``scene.light_boxes`` (and so the model cache's key), each user-like configuration draws every
    movable light uniformly inside its own box (the same seed: the same draws), and its reference and
    path-traced frames are Mitsuba's with every light on there (against ``lit_for_mitsuba`` directly)."""
    from omegaconf import OmegaConf

    from bench.rrf_run import budget_config, entry_scene, with_lights, xml_entry
    from bench.user_poses import draw_lights
    from experiments.bench_schemas import BenchRrfConfig
    from rrf.scene.point_lights import lit_for_mitsuba
    from rrf.scene.reference import render_reference
    from rrf.scene.training_data import user_views

    if not mi.variant().startswith("llvm"):
        pytest.skip("several point lights are tested in a vectorised Mitsuba variant")
    cool = [[300, 420, 280], [356, 470, 360]]
    cfg = OmegaConf.structured(BenchRrfConfig)
    cfg.scene.light_boxes = {"cool": cool}
    entry = with_lights(xml_entry(str(DATA_DIR / "scenes" / "lights" / "cornell_mm_two_point.xml")), cfg.scene)
    assert entry["light_boxes"] == {"cool": cool}
    assert OmegaConf.to_container(budget_config(cfg, "xml", "default", entry).scene.light_boxes) == {"cool": cool}
    scene = entry_scene(entry)
    drawn = draw_lights(scene, 40, seed=3)
    assert len(drawn) == 40 and all(d.shape == (1, 3) for d in drawn)
    P = np.concatenate(drawn)
    assert (P >= np.asarray(cool[0])).all() and (P <= np.asarray(cool[1])).all()
    assert np.ptp(P, axis=0).min() > 0.5 * np.min(np.subtract(cool[1], cool[0]))  # spread over the box
    np.testing.assert_array_equal(np.concatenate(draw_lights(scene, 40, seed=3)), P)
    views = user_views(scene, 2, 8, 8, 0, None)
    frames = bench.user_split_frames(scene, views, 4, 8, (11, 22), lights=drawn[:2])
    for k, (pt, ref) in enumerate(frames):
        with lit_for_mitsuba(scene, drawn[k]):
            want = render_reference(scene, views[k].camera, 8, seed=22 + k)
        np.testing.assert_array_equal(ref.full, want.full)
    assert scene.lights_on is None