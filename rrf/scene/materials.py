"""Per-object BSDF parameters for the RRF's augmented attributes (docs/design.md: ``a`` at x_p).

Each object gets a constant specular albedo (RGB, normal-incidence reflectance) and a roughness
(GGX alpha; 1.0 for purely diffuse). The diffuse albedo varies per pixel (textures) and is read in the
G-buffer through ``BSDF.eval_diffuse_reflectance``.

Modelled: diffuse, plastic, roughplastic, pplastic, conductor, roughconductor, principled (without
transmission); ``twosided`` (same BSDF on both sides), ``normalmap`` and ``bumpmap`` (the attributes
of the BSDF inside; the G-buffer normal is the unperturbed shading normal, so the network sees the
map's detail only through the exact direct light), and ``blendbsdf`` (weight-averaged attributes of
its two BSDFs; a textured weight only when both have the same attributes; no conductor inside, whose
diffuse albedo Mitsuba's blend would mix in).

Refused with ``UnsupportedBSDF`` (load turns it into a one-line SceneError naming the shape): BSDFs
that transmit light (dielectric, thindielectric, roughdielectric, principled with spec_trans > 0,
principledthin, polarizers, retarders), ``mask`` and ``null`` (the G-buffer would record an invisible
surface, not the one behind), hair, measured data, and any type not listed above.
"""
from __future__ import annotations

import numpy as np

# Mitsuba class name -> the XML plugin name a user wrote
PLUGIN_NAMES = {
    "SmoothDiffuse": "diffuse", "SmoothPlastic": "plastic", "RoughPlastic": "roughplastic",
    "PolarizedPlastic": "pplastic", "SmoothConductor": "conductor", "RoughConductor": "roughconductor",
    "Principled": "principled", "PrincipledThin": "principledthin", "SmoothDielectric": "dielectric",
    "RoughDielectric": "roughdielectric", "ThinDielectric": "thindielectric", "MaskBSDF": "mask",
    "Null": "null", "TwoSidedBRDF": "twosided", "NormalMap": "normalmap", "BumpMap": "bumpmap",
    "BlendBSDF": "blendbsdf", "LinearPolarizer": "polarizer", "LinearRetarder": "retarder",
    "CircularPolarizer": "circular", "Hair": "hair", "Measured": "measured",
    "MeasuredPolarized": "measured_polarized",
}

_REFUSED = {
    "dielectric": "it transmits light (the attributes describe opaque reflectors only)",
    "roughdielectric": "it transmits light (the attributes describe opaque reflectors only)",
    "thindielectric": "it transmits light (the attributes describe opaque reflectors only)",
    "principledthin": "it transmits light (the attributes describe opaque reflectors only)",
    "polarizer": "it transmits light (the attributes describe opaque reflectors only)",
    "retarder": "it transmits light (the attributes describe opaque reflectors only)",
    "circular": "it transmits light (the attributes describe opaque reflectors only)",
    "mask": "the G-buffer would record the cut-out surface at its holes, not the surface behind",
    "null": "the G-buffer would record an invisible surface, not the surface behind",
    "hair": "its fibre scattering has no diffuse/specular/roughness attributes",
    "measured": "measured data have no diffuse/specular/roughness attributes",
    "measured_polarized": "measured data have no diffuse/specular/roughness attributes",
}


class UnsupportedBSDF(ValueError):
    """A BSDF the RRF attributes cannot describe; the message names its type and why."""


def plugin_name(bsdf) -> str:
    name = bsdf.class_name()
    return PLUGIN_NAMES.get(name, name)


def children(bsdf, mi) -> dict:
    """Nested objects of a Mitsuba object by their traversal names (BSDFs, textures)."""
    kids = {}

    class _Collect(mi.TraversalCallback):
        def put(self, name, value, *flags):
            if isinstance(value, mi.Object):
                kids[name] = value

    bsdf.traverse(_Collect())
    return kids


def _values(params, suffix: str):
    """The first numeric parameter whose key ends with ``suffix``; None if absent."""
    for key in params.keys():
        if key == suffix or key.endswith("." + suffix) or key.endswith(suffix):
            try:
                return np.array(params[key], dtype=np.float64).ravel()
            except Exception:  # textures or non-numeric parameters
                return None
    return None


def _scalar(params, suffix: str, default: float, what: str) -> float:
    """A constant parameter; a textured one (no numeric value) is refused: per-object attributes
    need one value, and a silent default would describe another material."""
    base = suffix.split(".")[0]
    if not any(k == suffix or k.endswith("." + suffix) for k in params.keys()):
        if any(k.startswith(base + ".") or k.endswith("." + base) for k in params.keys()):
            raise UnsupportedBSDF(f"{what} with a textured {base} (per-object attributes need a constant)")
        return float(default)
    v = _values(params, suffix)
    if v is None or v.size == 0:
        raise UnsupportedBSDF(f"{what} with a textured {base} (per-object attributes need a constant)")
    return float(v[0])


def _rgb(v, default):
    if v is None or v.size == 0:
        return np.asarray(default, np.float64)
    return np.resize(v, 3).astype(np.float64)


def _dielectric_f0(eta: float) -> float:
    return float(((eta - 1.0) / (eta + 1.0)) ** 2)


def _alpha(params, what: str) -> float:
    """GGX/Beckmann alpha of a rough BSDF; anisotropic (alpha_u, alpha_v): their geometric mean."""
    keys = list(params.keys())
    if any(k.startswith("alpha_u") for k in keys):
        au = _scalar(params, "alpha_u.value", 0.1, what) if "alpha_u.value" in keys else _scalar(params, "alpha_u", 0.1, what)
        av = _scalar(params, "alpha_v.value", 0.1, what) if "alpha_v.value" in keys else _scalar(params, "alpha_v", 0.1, what)
        return float(np.sqrt(au * av))
    if "alpha.value" in keys:
        return _scalar(params, "alpha.value", 0.1, what)
    return _scalar(params, "alpha", 0.1, what)


def describe(bsdf, mi) -> tuple[np.ndarray, float, bool, bool]:
    """(specular albedo (3,), roughness alpha, is_glossy, has_diffuse_albedo) of one Mitsuba BSDF.

    Raises UnsupportedBSDF for a BSDF the attributes cannot describe (module docstring)."""
    name = plugin_name(bsdf)
    if name in _REFUSED:
        raise UnsupportedBSDF(f"{name}: {_REFUSED[name]}")
    params = mi.traverse(bsdf)
    kids = children(bsdf, mi)
    if name == "diffuse":
        return np.zeros(3), 1.0, False, True
    if name in ("plastic", "roughplastic", "pplastic"):
        eta = _values(params, "eta.value") if "eta.value" in params.keys() else _values(params, "eta")
        f0 = _dielectric_f0(float(eta[0]) if eta is not None else 1.49)
        spec = _rgb(_values(params, "specular_reflectance.value"), [1.0, 1.0, 1.0]) * f0
        alpha = _alpha(params, name) if name != "plastic" else 0.0
        return spec, alpha, True, True
    if name in ("conductor", "roughconductor"):
        eta = _rgb(_values(params, "eta.value"), [0.2, 0.92, 1.1])
        k = _rgb(_values(params, "k.value"), [3.9, 2.45, 2.14])
        f0 = ((eta - 1.0) ** 2 + k**2) / ((eta + 1.0) ** 2 + k**2)
        spec = f0 * _rgb(_values(params, "specular_reflectance.value"), [1.0, 1.0, 1.0])
        alpha = _alpha(params, name) if name == "roughconductor" else 0.0
        # no diffuse lobe: Mitsuba's default eval_diffuse_reflectance (pi * f(wi, normal)) would
        # give a view-dependent value above 1
        return spec, alpha, True, False
    if name == "principled":
        if _scalar(params, "spec_trans.value", 0.0, name) > 0.0:
            raise UnsupportedBSDF("principled with spec_trans > 0: it transmits light (the attributes describe opaque reflectors only)")
        metallic = _scalar(params, "metallic.value", 0.0, name)
        specular = _values(params, "specular")
        specular = float(specular[0]) if specular is not None else 0.5
        base = _rgb(_values(params, "base_color.value"), [0.5, 0.5, 0.5])
        if metallic > 0.0 and "base_color.value" not in params.keys():
            raise UnsupportedBSDF("principled with metallic > 0 and a textured base_color (its specular albedo "
                                  "would need to be constant)")
        rough = _scalar(params, "roughness.value", 0.5, name)
        spec = (1.0 - metallic) * 0.08 * specular + metallic * base
        return np.resize(spec, 3), rough * rough, True, True
    if name == "twosided":
        front, back = describe(kids["brdf_0"], mi), describe(kids["brdf_1"], mi)
        if plugin_name(kids["brdf_0"]) != plugin_name(kids["brdf_1"]) or not all(
                np.allclose(a, b) for a, b in zip(front, back)):
            raise UnsupportedBSDF("twosided with different front and back BSDFs (one set of attributes per object)")
        return front
    if name in ("normalmap", "bumpmap"):
        return describe(kids["nested_bsdf"], mi)
    if name == "blendbsdf":
        a, b = describe(kids["bsdf_0"], mi), describe(kids["bsdf_1"], mi)
        if not (a[3] and b[3]):
            raise UnsupportedBSDF("blendbsdf with a conductor inside (its diffuse albedo is not defined)")
        wv = _values(params, "weight.value")
        if wv is None:
            if not all(np.allclose(x, y) for x, y in zip(a, b)):
                raise UnsupportedBSDF("blendbsdf with a textured weight of two BSDFs with different attributes "
                                      "(per-object attributes need a constant weight)")
            return a
        w = float(np.clip(wv[0], 0.0, 1.0))
        spec = (1.0 - w) * a[0] + w * b[0]
        glossy_w = [(1.0 - w) if a[2] else 0.0, w if b[2] else 0.0]
        alpha = 1.0 if sum(glossy_w) == 0 else (glossy_w[0] * a[1] + glossy_w[1] * b[1]) / sum(glossy_w)
        return spec, float(alpha), bool(a[2] and w < 1.0) or bool(b[2] and w > 0.0), True
    raise UnsupportedBSDF(f"{name}: not a BSDF type the RRF attributes model")


def describe_shared(bsdf, mi, described: dict) -> tuple[np.ndarray, float, bool, bool]:
    """:func:`describe` of ``bsdf``, once per BSDF object: ``described`` ({bsdf: result or the
    UnsupportedBSDF}) holds what earlier calls found, so thousands of shapes sharing a few BSDFs
    traverse each BSDF once. The arrays are copies: each object owns its attributes."""
    if bsdf not in described:
        try:
            described[bsdf] = describe(bsdf, mi)
        except UnsupportedBSDF as exc:
            described[bsdf] = exc
    found = described[bsdf]
    if isinstance(found, UnsupportedBSDF):
        raise found
    spec, rough, glossy, diffuse = found
    return np.array(spec, np.float64, copy=True), rough, glossy, diffuse
