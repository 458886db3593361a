"""Exact pixel-centre G-buffers and direct light from Mitsuba ray casts.

Each pixel's primary ray goes through its centre (j + 0.5, i + 0.5) (no jitter, no filter). Outputs
are numpy arrays in a ``GBuffer`` pytree; background pixels (no hit) have depth +inf, object id -1,
position/normal/albedo 0 and a view vector equal to minus the ray direction.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rrf.scene.backend import is_vectorized, mitsuba_module
from rrf.scene.camera import Camera, primary_rays
from rrf.scene.load import LoadedScene
from rrf.scene.validation import SceneError
from rrf.scene.row_products import matmul


class GBuffer(NamedTuple):
    """Per-pixel surface attributes, each (H, W, C) float32 (object_id (H, W) int32).

    position: world hit point; normal: unit shading normal (world); depth: view depth (H, W);
    view: unit vector from the surface point toward the camera; ray_dir: unit primary ray direction;
    diffuse: diffuse albedo (linear RGB); specular: normal-incidence specular albedo; roughness:
    GGX alpha (H, W); object_id: index into LoadedScene.object_ids, -1 for background.
    """

    position: np.ndarray
    normal: np.ndarray
    depth: np.ndarray
    view: np.ndarray
    ray_dir: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    roughness: np.ndarray
    object_id: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.object_id >= 0

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape


def faces_away(scene: LoadedScene, g: GBuffer) -> np.ndarray:
    """bool, the shape of ``g.object_id``: hits seen from below their shading normal's hemisphere
    (normal . view <= 0) on an object whose BSDF has no back side (``scene.one_sided``). Mitsuba's
    one-sided BSDFs return 0 for every direction there (their cos_theta_i <= 0 test), so such a
    pixel's radiance is exactly 0, direct and indirect: the renderer shades it black and the
    training data leave it out. It happens where a mesh's interpolated vertex normals lean away
    from the viewer near a sharp edge (smooth normals on a low-poly shape) and on the back of a
    one-sided sheet. The normal is the unperturbed shading normal: under a normal or bump map
    Mitsuba tests the perturbed one, which can differ at grazing views."""
    oid = np.asarray(g.object_id)
    one_sided = np.append(np.asarray(scene.one_sided, bool), False)[oid]  # oid -1 (background) picks False
    if not one_sided.any():
        return one_sided
    n, v = np.asarray(g.normal, np.float32), np.asarray(g.view, np.float32)
    cos = n[..., 0] * v[..., 0] + n[..., 1] * v[..., 1] + n[..., 2] * v[..., 2]  # cheaper than einsum for 3 components
    return one_sided & (cos <= 0)


def vector_rows(v, dtype=np.float64) -> np.ndarray:
    """(N, 3) ``dtype`` of a Dr.Jit 3-vector (the scene layer's one conversion of them; float32 keeps
    Mitsuba's values as they are, float64 holds them exactly too).

    Evaluated first, then read one component at a time: a component of an evaluated array is a buffer
    copy, while converting the 3-vector at once runs a kernel with the ray count baked in (every new
    pixel-subset size would compile it again)."""
    import drjit as dr

    dr.eval(v)
    out = np.empty((dr.width(v), 3), dtype)
    for k in range(3):
        out[:, k] = np.asarray(v[k]).ravel()
    return out


def ray_arrays(origins: np.ndarray, dirs: np.ndarray):
    """Dr.Jit (Point3f, Vector3f) of rays (N, 3), gathered from one flat buffer.

    Gathering from a single buffer keeps the kernels' IR identical between calls (building the
    six arrays straight from numpy makes Mitsuba recompile its surface-interaction kernel on most
    calls); the column stride is an opaque variable, so calls with different ray counts share the
    kernels too (as a literal it would recompile them for every re-rendered pixel subset).
    """
    mi = mitsuba_module()
    import drjit as dr

    n = len(origins)
    cols = np.empty((6, n), np.float32)  # origins' then directions' components, each contiguous
    cols[:3] = np.asarray(origins).T
    cols[3:] = np.asarray(dirs).T
    buf = mi.Float(cols.ravel())
    idx = dr.arange(mi.UInt32, n)
    stride = dr.opaque(mi.UInt32, n)  # not a literal: a new ray count (a pixel subset) must not change the IR
    col = lambda c: dr.gather(mi.Float, buf, idx + c * stride)
    return mi.Point3f(col(0), col(1), col(2)), mi.Vector3f(col(3), col(4), col(5))


def trace_surface(scene: LoadedScene, origins: np.ndarray, dirs: np.ndarray):
    """Cast rays (N, 3) and return the Mitsuba SurfaceInteraction and ray (vectorised variant)."""
    mi = mitsuba_module()
    o, d = ray_arrays(origins, dirs)
    ray = mi.Ray3f(o, d)
    si = scene.mi_scene.ray_intersect(ray)
    return si, ray


def _unshadeable(scene: LoadedScene, count: int) -> SceneError:
    return SceneError(f"{count} ray hit(s) in scene {scene.name} map to no object (a shape the scene's object list "
                      "does not hold): they cannot be shaded")


def object_index(scene: LoadedScene, reg: np.ndarray, valid: np.ndarray, inst: np.ndarray | None = None) -> np.ndarray:
    """Map Dr.Jit registry ids of the hit shape (si.shape) and its instance (si.instance, 0 for none),
    each (N,), to indices into scene.object_ids; -1 where no hit. A hit that maps to no object
    raises SceneError (it would render black)."""
    inst = np.zeros_like(reg) if inst is None else inst
    if len(scene.registry_ids) == 0:
        if valid.any():
            raise _unshadeable(scene, int(valid.sum()))
        return -np.ones(len(reg), np.int64)
    base = int(max(scene.registry_ids.max(initial=0), reg.max(initial=0))) + 1
    keys = scene.instance_ids * base + scene.registry_ids
    order = np.argsort(keys)
    hit_keys = inst * base + reg
    pos = np.clip(np.searchsorted(keys[order], hit_keys), 0, len(keys) - 1)
    found = keys[order][pos] == hit_keys
    idx = np.where(found, order[pos], -1)
    idx[~valid] = -1
    if (valid & ~found).any():
        raise _unshadeable(scene, int((valid & ~found).sum()))
    return idx


def zero_conductor_diffuse(scene: LoadedScene, diffuse: np.ndarray, oid: np.ndarray) -> np.ndarray:
    """Conductors have no diffuse albedo (Mitsuba's fallback estimate for them is view-dependent)."""
    no_diffuse = np.append(~scene.has_diffuse, False)
    diffuse[no_diffuse[oid]] = 0.0  # oid -1 (background) picks the trailing False
    return diffuse


#: Above this many objects the G-buffer's calls over shapes run evaluated (a kernel per shape the
#: rays hit) instead of symbolic (one kernel that holds every shape): Dr.Jit traces a symbolic call
#: through each shape of the scene on every trace, so a frame of a 2,000-shape scene took 16 s and
#: of 10,000 shapes minutes, against under a second evaluated. Smaller scenes keep symbolic calls.
EVALUATED_CALLS_ABOVE = 256


def shape_calls(scene: LoadedScene):
    """The context the scene's ray casts run in (:data:`EVALUATED_CALLS_ABOVE`)."""
    import contextlib

    import drjit as dr

    if len(scene.object_ids) <= EVALUATED_CALLS_ABOVE:
        return contextlib.nullcontext()
    return dr.scoped_set_flag(dr.JitFlag.SymbolicCalls, False)


def _trace_attributes(scene: LoadedScene, origins, dirs, dtype=np.float64):
    """Vectorised: per-ray (valid, position, normal, t (float64), diffuse, object index) and the hit
    state; position, normal and diffuse as ``dtype`` (float32: Mitsuba's values, for the G-buffer).

    All outputs are evaluated by one kernel launch (``dr.eval``) before they are read."""
    with shape_calls(scene):
        return _trace_attributes_in(scene, origins, dirs, dtype)


def _trace_attributes_in(scene: LoadedScene, origins, dirs, dtype):
    mi = mitsuba_module()
    import drjit as dr

    si, ray = trace_surface(scene, origins, dirs)
    bsdf = si.bsdf(ray)
    valid_d = si.is_valid()
    diffuse_d = bsdf.eval_diffuse_reflectance(si, valid_d)
    reg_d = dr.reinterpret_array(mi.UInt32, si.shape)
    inst_d = dr.reinterpret_array(mi.UInt32, si.instance)
    dr.eval(si, valid_d, diffuse_d, reg_d, inst_d)
    valid = np.array(valid_d, bool).ravel()
    oid = object_index(scene, np.array(reg_d, np.int64).ravel(), valid, np.array(inst_d, np.int64).ravel())
    diffuse = zero_conductor_diffuse(scene, vector_rows(diffuse_d, dtype), oid)
    return ((valid, vector_rows(si.p, dtype), vector_rows(si.sh_frame.n, dtype), np.array(si.t, np.float64).ravel(),
             diffuse, oid), (si, ray))


def _direct_from_state(scene: LoadedScene, state, dtype=np.float64, pixels: np.ndarray | None = None) -> np.ndarray:
    """Direct light (N, 3) ``dtype`` at traced hits: one deterministic shadow ray to the point light
    times BSDF * cosine (exact for a point light; with several point lights, the carrier's,
    rrf.scene.point_lights). A fixed-lights scene: every emitter's, with what
    each ray sees of them (rrf.scene.lights.fixed_direct; ``pixels`` (N,) the rays' flat pixel
    indices pick each pixel's sample pattern, None: 0..N-1)."""
    mi = mitsuba_module()
    si, ray = state
    if scene.fixed_lights or scene.lit_beside:
        from rrf.scene.lights import fixed_direct

        ids = np.arange(dr_width(si)) if pixels is None else np.asarray(pixels)
        with shape_calls(scene):
            return vector_rows(fixed_direct(scene.mi_scene, si, ids, scene.direct_spp, scene.portals,
                                            scene.penumbra_spp, scene.environment_spp), dtype)
    if scene.point_lights:  # the carrier alone (its emitter, not a pick among the switched-off ones)
        from rrf.scene.point_lights import carrier_direct

        with shape_calls(scene):
            return vector_rows(carrier_direct(scene.mi_scene, si), dtype)
    with shape_calls(scene):
        bsdf = si.bsdf(ray)
        ds, em = scene.mi_scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), True, si.is_valid())
        f = bsdf.eval(mi.BSDFContext(), si, si.to_local(ds.d), si.is_valid())
        return vector_rows(f * em, dtype)


def dr_width(value) -> int:
    import drjit as dr

    return int(dr.width(value))


def _surface_attributes(scene: LoadedScene, origins, dirs):
    """Vectorised: per-ray (position, normal, t, diffuse, object index, direct light)."""
    attrs, state = _trace_attributes(scene, origins, dirs)
    return (*attrs, _direct_from_state(scene, state))


def _surface_attributes_scalar(scene: LoadedScene, origins, dirs):
    """Scalar-variant fallback: the same quantities, one ray at a time (slow; small images only)."""
    mi = mitsuba_module()
    if scene.fixed_lights or scene.lit_beside:
        raise SceneError(f"scene {scene.name}: its fixed lights need a vectorised Mitsuba variant (llvm_ad_rgb)")
    n = len(origins)
    valid = np.zeros(n, bool)
    pos, nrm, diffuse, direct = (np.zeros((n, 3)) for _ in range(4))
    t = np.full(n, np.inf)
    oid = -np.ones(n, np.int64)
    ctx = mi.BSDFContext()
    for k in range(n):
        ray = mi.Ray3f(mi.Point3f(*origins[k]), mi.Vector3f(*dirs[k]))
        si = scene.mi_scene.ray_intersect(ray)
        if not si.is_valid():
            continue
        valid[k] = True
        bsdf = si.bsdf(ray)
        diffuse[k] = np.array(bsdf.eval_diffuse_reflectance(si, True)).ravel()
        ds, em = scene.mi_scene.sample_emitter_direction(si, mi.Point2f(0.5, 0.5), True, True)
        direct[k] = np.array(bsdf.eval(ctx, si, si.to_local(ds.d), True) * em).ravel()
        pos[k], nrm[k], t[k] = np.array(si.p).ravel(), np.array(si.sh_frame.n).ravel(), float(si.t)
        oid[k] = next((i for i, o in enumerate(scene._objects) if o.shape == si.shape
                       and (o.instance == si.instance if o.instance is not None else si.instance is None)), -1)
        if oid[k] < 0:
            raise _unshadeable(scene, 1)
    diffuse = zero_conductor_diffuse(scene, diffuse, oid)
    return valid, pos, nrm, t, diffuse, oid, direct


def surface_attributes(scene: LoadedScene, origins: np.ndarray, dirs: np.ndarray):
    """(valid, position, normal, t, diffuse, object index, direct) for rays; float64 numpy."""
    if is_vectorized():
        return _surface_attributes(scene, origins, dirs)
    return _surface_attributes_scalar(scene, origins, dirs)


class TracedView(NamedTuple):
    """A traced G-buffer plus what direct lighting needs (hit state, or rays for scalar mode)."""

    gbuffer: GBuffer
    state: object
    origins: np.ndarray
    dirs: np.ndarray
    pixels: np.ndarray | None = None  # flat indices of the traced pixels (None: all); state/origins/dirs follow them


def gbuffer_rows(scene, cam, valid, pos, nrm, t, diffuse, oid, d) -> dict:
    """Per-ray G-buffer fields (GBuffer's names, float32 / int32 rows) of traced rays (depth in float64
    from t and the ray, then rounded; every other field selected in float32, which is where it ends)."""
    fwd = np.asarray(cam.target, np.float64) - np.asarray(cam.origin, np.float64)
    fwd /= np.linalg.norm(fwd)
    depth = np.where(valid, t * matmul(d, fwd), np.inf)
    miss = np.flatnonzero(~valid)

    def zero(a):  # float32 rows, 0 where no hit (a copy and a write of the misses: cheaper than np.where)
        out = np.array(a, np.float32)
        out[miss] = 0.0
        return out

    def per_object(values, cols: int):  # the hit object's row of a (K, cols) table; oid -1 (no hit) takes an appended 0 row
        table = np.zeros((len(values) + 1, cols), np.float32)
        table[:-1] = np.asarray(values, np.float32).reshape(-1, cols)
        return np.take(table, oid, axis=0)

    ray_dir = np.asarray(d, np.float32)
    return dict(position=zero(pos), normal=zero(nrm), depth=depth.astype(np.float32), view=-ray_dir, ray_dir=ray_dir,
                diffuse=zero(diffuse), specular=per_object(scene.specular, 3), roughness=per_object(scene.roughness, 1)[:, 0],
                object_id=oid.astype(np.int32))


def _assemble(scene, cam, valid, pos, nrm, t, diffuse, oid, d) -> GBuffer:
    """The full frame's G-buffer from one ray per pixel (row-major)."""
    H, W = cam.height, cam.width
    rows = gbuffer_rows(scene, cam, valid, pos, nrm, t, diffuse, oid, d)
    return GBuffer(**{k: v.reshape(H, W, *v.shape[1:]) for k, v in rows.items()})


def frame_of_rows(rows: GBuffer, pixels: np.ndarray, height: int, width: int) -> GBuffer:
    """The (height, width) G-buffer of a frame of which only ``pixels`` were traced: ``rows`` (fields
    (n, 1, ...), :func:`trace_rows`) at those pixels, every other pixel untraced background (depth inf,
    object id -1, zero vectors). The work follows the traced pixels (the full-frame arrays are only filled in)."""
    fill = {"depth": np.inf, "object_id": -1}
    out = {}
    for k, v in rows._asdict().items():
        r = v.reshape(v.shape[0], *v.shape[2:])
        full = np.full((height * width, *r.shape[1:]), fill.get(k, 0), r.dtype)
        full[pixels] = r
        out[k] = full.reshape(height, width, *r.shape[1:])
    return GBuffer(**out)


def _trace(scene: LoadedScene, cam: Camera, pixels: np.ndarray | None):
    """(attrs, state, origins, dirs, pixels) of the rays through ``pixels`` (None: every pixel)."""
    if pixels is not None:
        from rrf.scene.camera import check_pixels

        pixels = check_pixels(cam, pixels)
    o, d = primary_rays(cam, pixels)
    if is_vectorized() and len(o):  # Dr.Jit cannot make empty arrays: no rays go the (empty) scalar way
        attrs, state = _trace_attributes(scene, o, d, np.float32)
    else:
        valid, pos, nrm, t, diffuse, oid, _ = _surface_attributes_scalar(scene, o, d)
        attrs, state = (valid, pos, nrm, t, diffuse, oid), None
    return attrs, state, o, d, pixels


def trace_gbuffer(scene: LoadedScene, cam: Camera, pixels: np.ndarray | None = None) -> TracedView:
    """Stage 1 of a frame: the pixel-centre G-buffer (no lighting).

    ``pixels`` (flat row-major indices): cast primary rays for those pixels only (the re-render
    of a B-frame's failed pixels); the G-buffer keeps the frame's shape and every other pixel is
    untraced: background (object id -1, depth inf) with zero view and ray direction."""
    attrs, state, o, d, pixels = _trace(scene, cam, pixels)
    if pixels is None:
        return TracedView(_assemble(scene, cam, *attrs, d), state, o, d)
    rows = gbuffer_rows(scene, cam, *attrs, d)
    g = frame_of_rows(GBuffer(**{k: v[:, None] for k, v in rows.items()}), pixels, cam.height, cam.width)
    return TracedView(g, state, o, d, pixels)


def trace_rows(scene: LoadedScene, cam: Camera, pixels: np.ndarray) -> TracedView:
    """The G-buffer rows of the traced ``pixels`` only (sorted flat indices, ``check_pixels``): a
    :class:`TracedView` whose gbuffer fields are (n, 1, ...) in pixel order (view.pixels), no
    full-frame arrays (the B-frames' batched re-render; :func:`direct_rows` lights it)."""
    attrs, state, o, d, pixels = _trace(scene, cam, pixels)
    rows = gbuffer_rows(scene, cam, *attrs, d)
    return TracedView(GBuffer(**{k: v[:, None] for k, v in rows.items()}), state, o, d, pixels)


def _direct_of_rays(scene: LoadedScene, view: TracedView, hit: np.ndarray, position: np.ndarray) -> np.ndarray:
    """Direct light (n, 3) float32 of the view's traced rays with hit flags (n,) and positions (n, 3)
    (a fixed-lights scene: a miss keeps the environment it sees)."""
    if view.state is not None:
        direct = _direct_from_state(scene, view.state, np.float32, view.pixels)
    else:
        direct = _surface_attributes_scalar(scene, view.origins, view.dirs)[-1].astype(np.float32)
    if scene.fixed_lights or scene.lit_beside:
        if not np.isfinite(direct).all():
            raise SceneError(f"scene {scene.name}: direct light is not finite at {int((~np.isfinite(direct)).any(1).sum())} "
                             "pixel(s) (a surface point on a light?)")
        return direct
    direct[~hit] = 0.0  # a fresh array either way: written in place
    if scene.light_position is not None:
        zero_at_light(direct, position, scene.light_position)
    return direct


def zero_at_light(direct: np.ndarray, position: np.ndarray, light) -> None:
    """Zero, in place, the NaN direct light (N, 3) of rows whose position (N, 3) is exactly the point
    light's (to float32): no direction to the light is defined there and Mitsuba returns NaN; at any
    distance > 0 the 1/r^2 value is finite. Other NaNs are left for the caller's checks."""
    if not np.isnan(direct).any():
        return
    nan = np.flatnonzero(np.isnan(direct).any(axis=1))
    at_light = np.all(position[nan] == np.asarray(light, np.float32), axis=1)
    direct[nan[at_light]] = 0.0


def direct_rows(scene: LoadedScene, view: TracedView) -> np.ndarray:
    """Direct light (n, 3) float32 of a :func:`trace_rows` view, for the scene's current light."""
    g = view.gbuffer
    return _direct_of_rays(scene, view, g.hit.reshape(-1), g.position.reshape(-1, 3))


def direct_light(scene: LoadedScene, view: TracedView) -> np.ndarray:
    """Stage 2: the direct-only image (H, W, 3) for the scene's current light, from the traced hits."""
    H, W = view.gbuffer.shape
    rows = slice(None) if view.pixels is None else view.pixels  # shadow rays were cast for these pixels
    direct = _direct_of_rays(scene, view, view.gbuffer.hit.reshape(-1)[rows], view.gbuffer.position.reshape(-1, 3)[rows])
    if view.pixels is None:
        return direct.reshape(H, W, 3)
    full = np.zeros((H * W, 3), np.float32)
    full[view.pixels] = direct
    return full.reshape(H, W, 3)


def render_gbuffer(scene: LoadedScene, cam: Camera, with_direct: bool = True) -> tuple[GBuffer, np.ndarray | None]:
    """The pixel-centre G-buffer of ``cam`` and, if asked, the direct-only image (H, W, 3).

    Direct light: the point light's radiance through one shadow ray per pixel (exact for a point
    light at the pixel centre; no Monte Carlo noise); with fixed lights every emitter's
    (rrf.scene.lights.fixed_direct: delta lights exact, the others ``scene.direct_spp`` samples).
    """
    view = trace_gbuffer(scene, cam)
    return view.gbuffer, (direct_light(scene, view) if with_direct else None)
