"""rrf.scene.reference_cache: a stored reference equals a fresh trace, and anything its pixels
depend on (light, pose, camera, spp, seed) names another file."""
import numpy as np

from rrf.scene.reference import render_reference
from rrf.scene.reference_cache import cached_reference, reference_key


def test_cached_reference_equals_a_fresh_trace_and_is_read_back(scenes, tiny_camera, tmp_path):
    sc = scenes("cornell_box")
    cam = tiny_camera()
    first, loaded_first = cached_reference(sc, cam, 4, 3, tmp_path)
    again, loaded_again = cached_reference(sc, cam, 4, 3, tmp_path)
    fresh = render_reference(sc, cam, 4, seed=3)
    assert (loaded_first, loaded_again) == (False, True)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    for a, b, c in zip(first[:3], again[:3], fresh[:3]):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)  # the same seed traces the same paths
    assert again.spp == 4 and again.seconds == first.seconds
    _, loaded_none = cached_reference(sc, cam, 4, 3, None)
    assert not loaded_none


def test_every_input_of_the_pixels_changes_the_key(scenes, tiny_camera):
    sc = scenes("cornell_box")
    cam = tiny_camera()
    base = reference_key(sc, cam, 4, 3)
    assert reference_key(sc, cam, 4, 3) == base
    assert reference_key(sc, cam, 8, 3) != base
    assert reference_key(sc, cam, 4, 4) != base
    assert reference_key(sc, tiny_camera(fov=31.0), 4, 3) != base
    assert reference_key(sc, cam._replace(width=cam.width + 1), 4, 3) != base
    light = np.array(sc.light_position, np.float64)
    poses = sc.poses.copy()
    try:
        sc.set_light(light + np.array([0.01, 0.0, 0.0]))
        assert reference_key(sc, cam, 4, 3) != base
        sc.set_light(light)
        assert reference_key(sc, cam, 4, 3) == base
        sc.poses[0, 0, 3] += 0.01  # the key reads the pose array, not the geometry
        assert reference_key(sc, cam, 4, 3) != base
    finally:
        sc.poses[:] = poses
        sc.set_light(light)


def test_an_unreadable_file_is_traced_again(scenes, tiny_camera, tmp_path):
    sc = scenes("cornell_box")
    cam = tiny_camera()
    path = tmp_path / f"{reference_key(sc, cam, 4, 3)}.npz"
    path.write_bytes(b"not an npz")
    ref, loaded = cached_reference(sc, cam, 4, 3, tmp_path)
    assert not loaded and np.isfinite(ref.full).all()
    again, loaded = cached_reference(sc, cam, 4, 3, tmp_path)
    assert loaded
    np.testing.assert_array_equal(again.full, ref.full)
