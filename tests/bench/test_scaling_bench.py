"""experiments.bench_scaling (bench.scaling): synthetic models, exponent fits, override checks, and a tiny run."""
import json

import numpy as np
import pytest

from bench import results as R
from bench import scaling as S
from experiments import bench_scaling as B
from tests.paths import REPO

ROOT = REPO


def test_synthetic_model_has_the_size_of_a_trained_one():
    from rrf.model import ensemble, mlp

    m = S.synthetic_model([-1, -1, -1], [1, 1, 1], 16, [20, 10], ["position", "light", "normal"])
    assert m.num_leaves == 16 and m.hidden == (20, 10) and m.in_dim == 9
    assert m.num_params == 16 * mlp.num_params(9, (20, 10))
    X = np.random.default_rng(0).uniform(-1, 1, (500, 9)).astype(np.float32)
    y = np.asarray(ensemble.predict_grouped(m, X))
    assert y.shape == (500, 3) and np.isfinite(y).all()
    with pytest.raises(ValueError, match="powers of two"):
        S.synthetic_model([-1] * 3, [1] * 3, 12, [4], ["position"])


def test_fits_and_table():
    rows = [{"x": x, "series": "total", "ms": {"median": 2.0 * x ** 0.5, "min": 1.0, "max": 3.0}} for x in (1, 4, 16, 64)]
    rows += [{"x": x, "series": "rrf", "ms": {"median": 5.0, "min": 4.0, "max": 6.0}} for x in (1, 4, 16, 64)]
    fits = S.fits(rows)
    assert abs(fits["total"]["exponent"] - 0.5) < 1e-9 and abs(fits["rrf"]["exponent"]) < 1e-9
    table = S.format_fits({"costs": {"partitions": {"x_name": "leaves", "rows": rows, "fits": fits}}})
    assert "| partitions | total | 1..64 leaves | 2.00 .. 16.00 | 0.50 | 1.00 |" in table


def test_override_errors(capsys):
    from experiments.common import check_overrides

    with pytest.raises(SystemExit):
        check_overrides("bench_scaling", ["scaling.nope=1"])
    assert "unknown config key 'scaling.nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        check_overrides("bench_scaling", ["scaling.size=big"])
    assert "bad value for scaling.size" in capsys.readouterr().err
    check_overrides("bench_scaling", ["scaling.ns=[2,4]", "preset=debug", "render.repeats=2"])


def _cfg(overrides):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base=None):
        return compose(config_name="bench_scaling", overrides=overrides)


TINY = ["preset=debug", "scaling.resolutions=[16,24]", "scaling.size=16", "scaling.partitions=[1,4]", "scaling.lights=[1,2]",
        "scaling.ns=[2,4]", "scaling.bframe_size=16", "scaling.bframe_repeats=2", "scaling.leaves=4", "scaling.hidden=[4]",
        "scaling.leaf_counts=[2,4]", "scaling.leaf_samples=12", "scaling.leaf_steps=2", "scaling.leaf_frame_size=16",
        "scaling.triangle_counts=[100,2000]"]


def _check(res, out, costs):
    assert list(res["costs"]) == costs
    rec = json.loads((out / "results.json").read_text())
    rows = R.rows_bench_scaling(out / "results.json", rec)
    for cost in costs:
        c = rec["costs"][cost]
        assert c["rows"] and all(r["ms"]["min"] <= r["ms"]["median"] <= r["ms"]["max"] for r in c["rows"])
        assert all(f["exponent"] is not None for f in c["fits"].values())
    assert {r["cost"] for r in rows} == set(costs) and all(r["exponent"] is not None for r in rows)
    if "bframes_n" in costs:
        assert rec["costs"]["bframes_n"]["fits_extra"]["all_bframes vs n-1"]["exponent"] is not None
    if "bframes_n" in costs:  # structure and arithmetic of the B-frame sweep (no timing inequality: those flake)
        bf = rec["costs"]["bframes_n"]["rows"]
        rounds = max(int(rec["config"]["scaling"]["bframe_repeats"]), int(rec["info"]["repeats"]))
        ns = [int(n) for n in rec["config"]["scaling"]["ns"]]
        assert [(r["n"], r["series"]) for r in bf] == [(n, s) for n in ns for s in
                                                        ("per_bframe", "all_bframes", "per_shown_frame", "interpolate_wall")]
        assert all(r["ms"]["n"] == rounds and r["x"] == r["n"] for r in bf)
        by = {(r["n"], r["series"]): r for r in bf}
        for n in ns:  # cost per shown frame = (one I-frame + the n - 1 B-frames) / n, round by round
            i_ms = by[n, "per_shown_frame"]["iframe_ms"]
            assert by[n, "per_shown_frame"]["ms"]["median"] == pytest.approx((i_ms + by[n, "all_bframes"]["ms"]["median"]) / n)
        if 2 in ns:  # one B-frame per interval: all of them is that one
            assert by[2, "all_bframes"]["ms"] == pytest.approx(by[2, "per_bframe"]["ms"])


def test_leaves_cost(tmp_path, mi):
    """The leaves sweep: fits that end at exactly each leaf count (their parts add up to the round),
    frames of those counts with no compilation during the timed rounds, memory per count."""
    cfg = _cfg(TINY + ["scaling.costs=[leaves]", "render.repeats=1"])
    res = B.run_scaling(cfg, str(tmp_path))
    _check(res, tmp_path, ["leaves"])
    c = json.loads((tmp_path / "results.json").read_text())["costs"]["leaves"]
    by = {(r["x"], r["series"]): r["ms"]["median"] for r in c["rows"]}
    assert {s for _, s in by} == {"fit_round_per_leaf", "prepare", "train", "eval", "split", "fit_per_leaf",
                                  "traversal", "rrf", "total"}
    assert {x for x, _ in by} == {2, 4}
    assert c["compiles"]["count"] == 0 and c["compiles"]["frames"] == 2 * int(cfg.render.repeats)
    assert [m["x"] for m in c["memory"]] == [2, 4] and all(m["peak_rss_bytes"] > m["param_bytes"] > 0 for m in c["memory"])


@pytest.mark.parametrize("T", [1, 100, 2000])
def test_sphere_mesh_is_closed_outward_and_has_the_triangles(T):
    from bench.scaling_triangles import SPHERE_CENTRE, SPHERE_RADIUS, sphere_mesh

    pos, nrm, tri = sphere_mesh(T)
    n = int(round((1 + np.sqrt(1 + len(tri))) / 2))
    assert len(tri) >= T and len(tri) == 4 * n * n - 4 * n and (T < 24 or len(tri) < 1.2 * T + 50)
    assert np.allclose(np.linalg.norm(pos - SPHERE_CENTRE, axis=1), SPHERE_RADIUS) and np.allclose(np.linalg.norm(nrm, axis=1), 1)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, count = np.unique(edges, axis=0, return_counts=True)
    assert (count == 2).all()  # closed: every edge between two triangles
    a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    out = ((np.cross(b - a, c - a)) * ((a + b + c) / 3 - SPHERE_CENTRE)).sum(1)
    assert (out > 0).all()  # counter-clockwise seen from outside


def test_triangles_cost(tmp_path, mi):
    """The triangles sweep: every stage per count, x = the triangles Mitsuba holds (its mesh's face
    count plus the room's 12), the scenes written inside the run directory."""
    from rrf.scene.load import load_scene

    cfg = _cfg(TINY + ["scaling.costs=[triangles]", "render.repeats=1"])
    res = B.run_scaling(cfg, str(tmp_path))
    _check(res, tmp_path, ["triangles"])
    rows = res["costs"]["triangles"]["rows"]
    assert {r["series"] for r in rows} == {"gbuffer", "direct", "traversal", "rrf", "total"}
    xs = sorted({r["x"] for r in rows})
    for T, x in zip((100, 2000), xs):
        scene = load_scene("xml", str(tmp_path / "triangle_scenes" / f"triangles_{T}.xml"))
        faces = [s.face_count() for s in scene.mi_scene.shapes() if s.id() == "sphere"]
        assert faces and x == faces[0] + 12 and faces[0] >= T


def test_leaf_fit_ends_at_the_leaf_count():
    from omegaconf import OmegaConf

    from bench.scaling_leaves import _fit_times, fit_to_leaves

    rep = fit_to_leaves(8, OmegaConf.create({"leaf_samples": 12, "leaf_steps": 2, "hidden": [4]}))
    assert rep["num_leaves"] == 8 and [r["trained"] for r in rep["rounds"]] == [1, 2, 4, 8]
    t = _fit_times(rep)
    last = rep["rounds"][-1]
    parts = sum(last[p] for p in ("prepare_s", "train_s", "eval_s", "split_s"))
    assert parts <= last["round_s"] * 1.001 and t["fit_round_per_leaf"] == pytest.approx(1e3 * last["round_s"] / 8)
    with pytest.raises(ValueError, match="powers of two"):
        fit_to_leaves(6, OmegaConf.create({"leaf_samples": 12, "leaf_steps": 2, "hidden": [4]}))


def test_tiny_run(tmp_path, mi):
    cfg = _cfg(TINY + ["scaling.costs=[partitions,bframes_n]"])
    res = B.run_scaling(cfg, str(tmp_path))
    _check(res, tmp_path, ["partitions", "bframes_n"])
    assert (tmp_path / "scaling.png").is_file()


@pytest.mark.slow
def test_tiny_run_every_cost(tmp_path, mi):
    res = B.run_scaling(_cfg(TINY), str(tmp_path))
    _check(res, tmp_path, list(S.COSTS))


def test_frames_are_timed_in_motion(monkeypatch, mi):
    """Each round renders a new state (camera, light, object); the scene is put back after each."""
    from rrf.realtime import renderer
    from rrf.scene.load import load_scene

    scene = load_scene("cornell_box")
    seen = []
    real = renderer.render_frame

    def spy(sc, model, cam, lights, colors=None, pixels=None):
        seen.append((tuple(cam.origin), tuple(np.ravel(lights)), sc.poses.copy()))
        return real(sc, model, cam, lights, colors, pixels)

    monkeypatch.setattr(renderer, "render_frame", spy)
    model = S.synthetic_model(*scene.bbox, 4, [4], ["position", "light", "normal", "diffuse"])
    cam = S.default_camera(scene, 12, 12)
    light0 = np.array(scene.light_position)
    task = S.frame_tasks(scene, {"a": (model, cam, light0[None])}, 3)["a"]
    for r in (-1, 0, 1, 2):
        assert set(task(r)) >= {"gbuffer", "rrf", "total"}
    assert len({o for o, _, _ in seen}) == 4 and len({l for _, l, _ in seen}) == 4
    assert not np.allclose(seen[0][2], seen[-1][2])  # the object moved
    np.testing.assert_allclose(scene.light_position, light0)
    np.testing.assert_allclose(scene.poses, np.broadcast_to(np.eye(4), scene.poses.shape))


def test_leaf_counts_must_be_powers_of_two():
    cfg = _cfg(TINY + ["scaling.leaf_counts=[64,100]"])
    with pytest.raises(ValueError, match=r"scaling.leaf_counts must be powers of two, got \[100\]"):
        S.check_section(cfg.scaling, 2)
    with pytest.raises(ValueError, match="scaling.leaf_frame_size must be >= 1"):
        S.check_section(_cfg(TINY + ["scaling.leaf_frame_size=0"]).scaling, 2)
