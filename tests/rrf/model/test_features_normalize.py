"""Attribute registry, selection and assembly (rrf/features.py) and normalisation (rrf/normalize.py)."""
import numpy as np
import pytest

from rrf.model import features, normalize


def _arrays(n=50, seed=0, diffuse_only=False, fixed_light=False):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    d = {
        "position": rng.uniform(-1, 1, (n, 3)),
        "view": v / np.linalg.norm(v, axis=1, keepdims=True),
        "light": np.tile([[0.1, 1.9, 0.2]], (n, 1)) if fixed_light else rng.uniform(-1, 1, (n, 3)),
        "normal": np.tile([[0.0, 1.0, 0.0]], (n, 1)),
        "diffuse": rng.uniform(0, 1, (n, 3)),
        "specular": np.zeros((n, 3)) if diffuse_only else rng.uniform(0, 0.5, (n, 3)),
        "roughness": np.full((n, 1), 0.3),
    }
    return {k: a.astype(np.float32) for k, a in d.items()}


def test_registry_order_and_widths():
    assert features.NAMES[0] == "position"
    assert features.total_width(features.ATTRIBUTES) == 23
    assert features.slices(features.ATTRIBUTES)["roughness"] == slice(22, 23)
    assert features.light_block(features.ATTRIBUTES) == (6, True)


def test_select_drops_view_for_diffuse_constant_params_and_fixed_light():
    sel = features.select_attributes(_arrays(diffuse_only=True, fixed_light=True))
    assert [n for n, _ in sel] == ["position", "normal", "diffuse"]
    sel = features.select_attributes(_arrays())
    # roughness constant -> dropped; normal constant but always kept
    assert [n for n, _ in sel] == ["position", "view", "light", "to_light", "normal", "diffuse", "specular"]
    sel = features.select_attributes(_arrays(), all_diffuse=True)
    assert "view" not in dict(sel) and "specular" not in dict(sel)


def test_override_validated_and_honoured():
    arr = _arrays()
    sel = features.select_attributes(arr, override=["normal", "position", "roughness"])
    assert sel == (("position", 3), ("normal", 3), ("roughness", 1))
    with pytest.raises(ValueError, match="colour"):
        features.select_attributes(arr, override=["position", "colour"])
    with pytest.raises(ValueError, match="position"):
        features.select_attributes(arr, override=["normal"])


def test_assemble_split_roundtrip_and_errors():
    arr = _arrays()
    att = features.select_attributes(arr)
    X = features.assemble(arr, att)
    assert X.dtype == np.float32 and X.shape == (50, features.total_width(att))
    back = features.split(X, att)
    full = features.with_derived(arr)  # to_light is derived, not in the arrays
    for n, _ in att:
        np.testing.assert_array_equal(back[n], full[n])
    with pytest.raises(ValueError, match="bogus"):
        features.as_attributes(["position", "bogus"])
    with pytest.raises(ValueError, match="first"):
        features.as_attributes(["normal", "position"])
    bad = dict(arr, normal=arr["normal"][:10])
    with pytest.raises(ValueError, match="normal"):
        features.assemble(bad, att)


def test_flat_leaf_normalisation_finite_and_in_range():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (100, 4)).astype(np.float32)
    X[:, 1] = 0.25  # flat along one axis (e.g. a floor)
    lo, hi = X.min(0), X.max(0)
    c, s = normalize.box_affine(lo, hi, floor=np.full(4, 1e-3))
    assert np.all(np.isfinite(c)) and np.all(np.isfinite(s))
    Xn = np.asarray(normalize.apply_inputs(X, c, s))
    assert np.all(np.isfinite(Xn)) and np.all(np.abs(Xn) <= 1 + 1e-6)
    np.testing.assert_allclose(Xn[:, 1], 0.0, atol=1e-6)
    # zero floor still finite; inputs far outside are clipped
    c0, s0 = normalize.box_affine(lo, hi, floor=0.0)
    assert np.all(np.isfinite(s0))
    far = np.asarray(normalize.apply_inputs(np.full((1, 4), 1e30, np.float32), c0, s0))
    assert np.all(np.abs(far) <= normalize.DEFAULT_CLIP)
    m, sc = normalize.leaf_output_norm(np.zeros((10, 3)), floor=1e-4)
    assert sc > 0 and np.all(m == 0)
