"""Two point lights end to end (rrf.scene.point_lights): ``train_rrf`` of the millimetre Cornell box
lit by two point lights (its sidecar's light box, ``scene.movable_lights=[cool]``) trains one RRF of a
unit point light; a frame's indirect light is the sum of the model at each light times its intensity
and its direct light the sum of each light's; ``render_rrf`` renders both lights by default, moves the
movable one with ``light=``, and refuses a wrong count in one line (exit 2, no output)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.paths import REPO
from tests.rrf.realtime.tiny_runs import TINY, run_command

TWO_POINT = REPO / "tests" / "data" / "scenes" / "lights" / "cornell_mm_two_point.xml"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("two_point")
    proc = run_command("train_rrf", "scene=xml", f"scene.path={TWO_POINT}", "scene.movable_lights=[cool]", *TINY,
                       f"data.cache_dir={d / 'cache'}", f"hydra.run.dir={d / 'run'}", cwd=d)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return d / "run"


def test_trains_one_unit_light_model(run_dir):
    m = json.loads((run_dir / "metrics.json").read_text())
    assert "light" in m["attributes"] and np.isfinite(m["test_relmse_indirect"])


def test_frame_is_the_sum_over_lights(run_dir, mi):
    """Indirect: the model at each light times its intensity, summed (against one render per light,
    to 1e-6 relative of the frame's largest value: the two renders add the same terms in another
    order); direct: each light's exact direct light, summed."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("several point lights are tested in a vectorised Mitsuba variant")
    from rrf.realtime.renderer import render_frame, scene_light_set
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera

    scene, model, _ = load_run(str(run_dir))
    assert [s.movable for s in scene.point_lights] == [False, True]
    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 16, 16)
    L, C = scene_light_set(scene, light=[300.0, 420.0, 300.0])
    both = render_frame(scene, model, cam, L, C, blend=0.0)
    each = [render_frame(scene, model, cam, L[k:k + 1], C[k:k + 1], blend=0.0) for k in range(2)]
    for part in ("indirect", "direct"):
        total = getattr(each[0], part) + getattr(each[1], part)
        scale = float(np.abs(total).max())
        assert scale > 0
        np.testing.assert_allclose(getattr(both, part), total, rtol=1e-6, atol=1e-6 * scale)
    # the model's own output at the moved light, scaled by that light's intensity
    unit = render_frame(scene, model, cam, L[1:2], blend=0.0).indirect
    np.testing.assert_allclose(each[1].indirect, unit * C[1].astype(np.float32), rtol=1e-6, atol=1e-6 * scale)


def test_render_rrf_renders_both_lights_and_refuses_a_wrong_count(run_dir, tmp_path):
    out = tmp_path / "f.exr"
    cam = ["camera.width=12", "camera.height=12", "render.repeats=1"]
    proc = run_command("render_rrf", f"run_dir={run_dir}", *cam, "light=[300,420,300]", f"out={out}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads(Path(str(out) + ".json").read_text())["num_lights"] == 2
    for arg, words in (("lights=[[300,420,300],[250,420,300]]", "1 movable point light(s) ['cool']"),
                       ("light_colors=[[1,1,1]]", "colours are the file's")):
        bad = tmp_path / "g.exr"
        proc = run_command("render_rrf", f"run_dir={run_dir}", *cam, arg, f"out={bad}", cwd=tmp_path)
        lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
        assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines
        assert not bad.exists() and not Path(str(bad) + ".json").exists()


MEASURE = ["preset=debug", "data.width=32", "data.height=32", "data.spp=128", "data.train_lights=12",
           "data.train_cameras=2", "data.val_lights=2", "data.val_cameras=1", "data.test_lights=2",
           "data.test_cameras=1", "partition.max_leaves=8", "partition.max_depth=3", "train.iterations=300"]


@pytest.mark.slow
def test_two_light_indirect_against_mitsuba(mi, tmp_path):
    """The two-light frame's indirect light (the sum of one unit-light RRF at both lights times their
    intensities) against Mitsuba's path-traced indirect light of the file with both lights on (2048 spp,
    32x32), beside the one-light scene's (``cornell_mm_point``, the same budget, its light where the
    file puts it): the combination adds no error of its own beyond the model's; the same with cool
    moved inside a box of its own, against Mitsuba with both lights on there (measured:
    docs/results/lights.md)."""
    if not mi.variant().startswith("llvm"):
        pytest.skip("several point lights are tested in a vectorised Mitsuba variant")
    from frames.metrics import relmse
    from rrf.realtime.renderer import render_frame, scene_light_set
    from rrf.realtime.runs import load_run
    from rrf.scene.camera import make_camera
    from rrf.scene.load import load_scene
    from rrf.scene.reference import render_reference

    cam = make_camera((278.0, 273.0, -760.0), (278.0, 273.0, 280.0), (0.0, 1.0, 0.0), 40.0, 32, 32)
    errors = {}
    for name in ("cornell_mm_two_point", "cornell_mm_point"):
        xml = TWO_POINT.parent / f"{name}.xml"
        proc = run_command("train_rrf", "scene=xml", f"scene.path={xml}", *MEASURE, f"data.cache_dir={tmp_path / 'cache'}",
                           f"hydra.run.dir={tmp_path / name}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]
        scene, model, _ = load_run(str(tmp_path / name))
        if scene.point_lights:
            L, C = scene_light_set(scene)
            (tmp_path / "meshes").symlink_to(xml.parent / "cornell_mm_meshes")
            both_on = tmp_path / "both_on.xml"  # no sidecar: both lights fixed, as the file places them
            both_on.write_text(xml.read_text().replace("cornell_mm_meshes/", "meshes/"))
            ref_scene = load_scene("xml", str(both_on), camera_box=[cam.origin] * 2, target_box=[cam.target] * 2)
        else:
            L, C, ref_scene = np.asarray(scene.light_position)[None], None, scene
        frame = render_frame(scene, model, cam, L, C, blend=0.0)
        ref = render_reference(ref_scene, cam, 2048, seed=7).indirect
        hit = frame.gbuffer.hit
        errors[name] = relmse(frame.indirect[hit], ref[hit])
        if scene.point_lights:  # each light alone against its own unit-light reference, and the references' noise
            lin = np.zeros_like(ref)
            for k in range(len(L)):
                scene.set_light(L[k])
                one = render_reference(scene, cam, 2048, seed=11 + k).indirect * C[k].astype(np.float32)
                lin += one
                alone = render_frame(scene, model, cam, L[k:k + 1], C[k:k + 1], blend=0.0).indirect
                errors[f"light {k} alone"] = relmse(alone[hit], one[hit])
            errors["references' noise"] = relmse(lin[hit], ref[hit])
            # cool moved inside a box of its own (the same training region: this model): the RRF at both
            # lights against Mitsuba's with both on there (rrf.scene.point_lights.lit_for_mitsuba)
            from rrf.scene.point_lights import frame_lights, lit_for_mitsuba

            own = load_scene("xml", str(xml), light_boxes={"cool": [[300, 420, 280], [356, 470, 360]]})
            Lm, Cm = frame_lights(own, [[345.0, 465.0, 350.0]])
            moved = render_frame(own, model, cam, Lm, Cm, blend=0.0).indirect
            with lit_for_mitsuba(own, [[345.0, 465.0, 350.0]]):
                ref_moved = render_reference(own, cam, 2048, seed=17).indirect
            errors["cornell_mm_two_point, cool moved"] = relmse(moved[hit], ref_moved[hit])
    print("indirect relMSE against Mitsuba:", errors)
    assert errors["cornell_mm_two_point"] <= 2.0 * errors["cornell_mm_point"] + 1e-3, errors
    assert errors["cornell_mm_two_point, cool moved"] <= 2.0 * errors["cornell_mm_point"] + 1e-3, errors


COOL_BOX = "{cool:[[300,420,280],[356,470,360]]}"  # cool's own box, inside the sidecar's light box


def test_main_job_moves_one_light_in_its_own_box(tmp_path):
    """The main job on the two-point scene with ``cool`` movable in its own box: cool crosses its box
    (the one light's path, clipped to that box), warm stays; every frame's indirect light is the model
    at both lights, the references Mitsuba's with both on; metrics.json and the report say which light
    moved and how far."""
    from rrf.scene.extent import length_unit
    from rrf.scene.load import load_scene

    out = tmp_path / "anim"
    proc = run_command("animate", "scene=xml", f"scene.path={TWO_POINT}", f"scene.light_boxes={COOL_BOX}", *TINY,
                       f"animate.out_dir={out}", f"data.cache_dir={tmp_path / 'cache'}", f"hydra.run.dir={tmp_path / 'run'}",
                       "camera.width=24", "camera.height=24", "animate.frames=4", "animate.n=4", "animate.reference_every=4",
                       cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    m = json.loads((out / "metrics.json").read_text())
    assert m["moving"]["lights"] == ["cool"] and m["moving"]["fixed_lights"] == ["warm"] and m["moving"]["camera"]
    moved = m["pixel_motion"]["lights"]["cool"]
    unit = length_unit(load_scene("xml", str(TWO_POINT), light_boxes={"cool": [[300, 420, 280], [356, 470, 360]]}))
    # 0.3 scene units across x and 0.15 along z through the box's centre, clipped to its 56 x 60 (x, z) mm
    want = np.hypot(min(0.3 * unit, 56.0), min(0.15 * unit, 80.0))
    assert abs(moved["world"] - want) < 1e-6 * unit, (moved, want)
    assert all(np.isfinite(r["relmse"]) and r["relmse"] < 1.0 for r in m["frames"] if "relmse" in r)
    text = (out / "report.md").read_text()
    assert f"point light cool moves {moved['world']:.4g} world units" in text and "point light warm stays" in text


def test_render_rrf_refuses_a_light_outside_its_own_box(tmp_path):
    """A light trained in the shared light box but given its own box: ``render_rrf`` renders it inside
    that box and refuses a position outside it (yet inside the training region) in one line."""
    run = tmp_path / "run"
    proc = run_command("train_rrf", "scene=xml", f"scene.path={TWO_POINT}", f"scene.light_boxes={COOL_BOX}", *TINY,
                       f"data.cache_dir={tmp_path / 'cache'}", f"hydra.run.dir={run}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cam = ["camera.width=12", "camera.height=12", "render.repeats=1"]
    good = tmp_path / "in.exr"
    proc = run_command("render_rrf", f"run_dir={run}", *cam, "light=[310,430,300]", f"out={good}", cwd=tmp_path)
    assert proc.returncode == 0 and good.exists(), proc.stderr[-3000:]
    bad = tmp_path / "out.exr"
    proc = run_command("render_rrf", f"run_dir={run}", *cam, "light=[250,430,300]", f"out={bad}", cwd=tmp_path)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2 and len(lines) == 1 and "light 'cool' at [250.0, 430.0, 300.0] leaves its box" in lines[0], lines
    assert not bad.exists() and not Path(str(bad) + ".json").exists()


def test_per_light_boxes_equal_to_the_shared_box_train_the_same_model(tmp_path):
    """``scene.light_boxes`` with cool's box the shared light box (warm inside it) and no light box:
    the training region is that box, so the model is the shared box's, parameter for parameter."""
    import jax

    from rrf.realtime.runs import load_run

    models = {}
    bare = tmp_path / "bare.xml"  # no sidecar: the training region comes from the boxes alone
    (tmp_path / "meshes").symlink_to(TWO_POINT.parent / "cornell_mm_meshes")
    bare.write_text(TWO_POINT.read_text().replace("cornell_mm_meshes/", "meshes/"))
    side = json.loads(TWO_POINT.with_suffix(".boxes.json").read_text())
    boxes = [f"scene.camera_box={side['camera_box']}", f"scene.target_box={side['target_box']}"]
    box = str(side["light_box"]).replace(" ", "")
    for name, lights in (("shared", [f"scene.light_box={box}", "scene.movable_lights=[cool]"]),
                         ("own", [f"scene.light_boxes={{cool:{box}}}"])):
        proc = run_command("train_rrf", "scene=xml", f"scene.path={bare}", *boxes, *lights, *TINY,
                           f"data.cache_dir={tmp_path / name / 'cache'}", f"hydra.run.dir={tmp_path / name / 'run'}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-3000:]
        scene, models[name], _ = load_run(str(tmp_path / name / "run"))
        assert scene.point_lights[1].movable
    np.testing.assert_array_equal(*(np.asarray(load_run(str(tmp_path / n / "run"))[0].light_box) for n in ("shared", "own")))
    a, b = (jax.tree_util.tree_leaves(models[n]) for n in ("shared", "own"))
    assert len(a) == len(b) and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(a, b))
