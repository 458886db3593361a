"""Training views that cover light and view space (rrf.scene.training_data): every view its own
light, camera and fov; splits and the benchmark's user-like configurations from independent streams
of one seed; a bad fov range is a one-line error."""
import numpy as np
import pytest

from rrf.scene import training_data as td

SIZES = dict(width=8, height=8)


def _key(v):
    return tuple(np.round(v.light, 12)), tuple(np.round(np.r_[v.camera.origin, v.camera.target], 12))


def test_every_train_view_has_its_own_light_camera_and_fov(scenes):
    sc = scenes("cornell_box")
    views = td.sample_views(sc, "train", 6, 4, 8, 8, 0, fov_range=[30.0, 50.0])
    lights = {_key(v)[0] for v in views}
    cams = {_key(v)[1] for v in views}
    fovs = np.array([v.camera.fov for v in views])
    assert len(views) == 24 and len(lights) == 24 and len(cams) == 24 and len(np.unique(fovs)) == 24
    assert ((fovs >= 30.0) & (fovs <= 50.0)).all()
    for v in views:  # inside the scene's boxes
        assert (sc.light_box[0] <= v.light).all() and (v.light <= sc.light_box[1]).all()
        assert (sc.camera_box[0] <= v.camera.origin).all() and (v.camera.origin <= sc.camera_box[1]).all()
        assert (sc.target_box[0] <= v.camera.target).all() and (v.camera.target <= sc.target_box[1]).all()
    c = td.coverage(views, samples=99)
    assert c == {"views": 24, "distinct_lights": 24, "distinct_cameras": 24, "distinct_fovs": 24,
                 "fov_range": [float(fovs.min()), float(fovs.max())], "samples": 99}
    # the default range: the scene's fov -+ 20 %; the former grid: L + C distinct, one fov
    f = sc.defaults.camera_fov
    d = np.array([v.camera.fov for v in td.sample_views(sc, "train", 6, 4, 8, 8, 0)])
    assert ((d >= 0.8 * f) & (d <= 1.2 * f)).all()
    g = td.coverage(td.sample_views(sc, "train", 6, 4, 8, 8, 0, layout="grid"))
    assert (g["distinct_lights"], g["distinct_cameras"], g["fov_range"]) == (6, 4, [f, f])


def test_splits_and_user_split_are_independent_streams(scenes):
    sc = scenes("cornell_box")
    spec = td.DataSpec({"train": 8, "val": 2, "test": 2}, {"train": 3, "val": 1, "test": 1}, 8, 8, 4, 8, 5)
    drawn = {s: td.spec_views(sc, spec, s) for s in td.SPLITS}
    drawn["user"] = td.user_views(sc, 16, 8, 8, seed=5)
    for a in drawn:
        for b in drawn:
            if a < b:
                ka, kb = [{_key(v) for v in drawn[x]} for x in (a, b)]
                assert not {k[0] for k in ka} & {k[0] for k in kb}, (a, b)  # no shared light
                assert not {k[1] for k in ka} & {k[1] for k in kb}, (a, b)  # no shared camera
    again = td.user_views(sc, 16, 8, 8, seed=5)
    assert all(_key(u) == _key(v) and u.camera.fov == v.camera.fov for u, v in zip(drawn["user"], again))
    other = td.user_views(sc, 16, 8, 8, seed=6)
    assert not {_key(v) for v in other} & {_key(v) for v in drawn["user"]}


@pytest.mark.parametrize("bad, words", [([50, 10], "0 < lo <= hi < 180"), ([0, 40], "0 < lo <= hi < 180"),
                                        ([30, 180], "0 < lo <= hi < 180"), ([40], "must be [lo, hi]"),
                                        ("wide", "must be [lo, hi]"), ([float("nan"), 40], "0 < lo <= hi < 180")])
def test_bad_fov_range_is_one_line(bad, words):
    from types import SimpleNamespace

    d = SimpleNamespace(width=8, height=8, spp=4, views_per_shard=8, layout="independent",
                        **{f"{s}_{k}": 1 for s in td.SPLITS for k in ("lights", "cameras")})
    with pytest.raises(ValueError) as ex:
        td.spec_from_config(d, 0, bad)
    msg = str(ex.value)
    assert words in msg and "scene.fov_range" in msg and "\n" not in msg


def test_layout_and_fov_range_are_in_the_data_key(scenes):
    sc = scenes("cornell_box")
    base = td.DataSpec({"train": 2, "val": 1, "test": 1}, {"train": 1, "val": 1, "test": 1}, 8, 8, 4, 8, 0)
    keys = {td.dataset_key(sc, s) for s in (base, td.DataSpec(**{**base.__dict__, "layout": "grid"}),
                                            td.DataSpec(**{**base.__dict__, "fov_range": (30.0, 40.0)}))}
    assert len(keys) == 3
    with pytest.raises(ValueError, match="data.layout must be one of independent, grid"):
        td.sample_views(sc, "train", 2, 1, 8, 8, 0, layout="diagonal")
