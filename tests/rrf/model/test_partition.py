"""kd-tree build, jitted lookup vs brute force, expanded boxes (rrf/partition.py)."""
import numpy as np
import pytest

from rrf.model import partition


def _tree():
    t = partition.root_tree([-1.0, -0.5, 0.0], [3.0, 0.5, 1.0])
    t, origin = partition.split_leaves(t, [0])
    assert origin.tolist() == [0, 0]
    t, origin = partition.split_leaves(t, [1])
    t, origin = partition.split_leaves(t, [0, 2])
    assert origin.tolist() == [0, 1, 2, 0, 2]
    return t


def test_split_is_midpoint_of_longest_axis():
    t = partition.root_tree([0, 0, 0], [1, 4, 2])
    t2, _ = partition.split_leaves(t, [0])
    assert int(t2.axis[0]) == 1 and float(t2.split[0]) == 2.0
    lo, hi = t2.leaf_boxes()
    np.testing.assert_array_equal(hi[0], [1, 2, 2])
    np.testing.assert_array_equal(lo[1], [0, 2, 0])
    assert t2.depth == 1 and t2.num_leaves == 2
    with pytest.raises(ValueError):
        partition.split_leaves(t2, [5])


def test_lookup_matches_bruteforce_random_planes_outside():
    t = _tree()
    u = partition.uniform_tree([-1, -1, -1], [1, 2, 1], 4)
    for tree in (t, u):
        rng = np.random.default_rng(0)
        lo, hi = np.asarray(tree.lo[0]), np.asarray(tree.hi[0])
        inside = rng.uniform(lo, hi, (500, 3))
        outside = rng.uniform(lo - 2 * (hi - lo), hi + 2 * (hi - lo), (300, 3))
        # points exactly on every split plane (and on the root faces)
        internal = np.flatnonzero(np.asarray(tree.axis) >= 0)
        on = rng.uniform(lo, hi, (len(internal) * 4, 3))
        for j, n in enumerate(np.repeat(internal, 4)):
            on[j, tree.axis[n]] = tree.split[n]
        faces = rng.uniform(lo, hi, (6, 3))
        for a in range(3):
            faces[2 * a, a], faces[2 * a + 1, a] = lo[a], hi[a]
        pts = np.concatenate([inside, outside, on, faces]).astype(np.float32)
        got = np.asarray(partition.lookup(tree, pts))
        np.testing.assert_array_equal(got, partition.lookup_bruteforce(tree, pts))
        assert got.min() >= 0 and got.max() < tree.num_leaves


def test_tie_rule_points_on_plane_go_right():
    t, _ = partition.split_leaves(partition.root_tree([0, 0, 0], [2, 1, 1]), [0])
    ids = np.asarray(partition.lookup(t, np.array([[1.0, 0.5, 0.5], [np.nextafter(np.float32(1), np.float32(0)), 0.5, 0.5]], np.float32)))
    assert ids.tolist() == [1, 0]


def test_expanded_boxes_contain_neighbours_overlap():
    t = partition.uniform_tree([0, 0, 0], [1, 1, 1], 2)
    lo, hi = t.leaf_boxes()
    elo, ehi = partition.expand_boxes(lo, hi, overlap=0.1)
    np.testing.assert_allclose(elo, lo - 0.1 * (hi - lo))
    np.testing.assert_allclose(ehi, hi + 0.1 * (hi - lo))
    p = np.array([[0.52, 0.2, 0.2]])  # just right of the x = 0.5 plane
    inside = [partition.in_box(p, elo[l], ehi[l])[0] for l in range(t.num_leaves)]
    assert sum(inside) >= 2
