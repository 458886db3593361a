"""Primary and shadow rays of several scene states in one Mitsuba launch, with nothing moved.

A B-frame interval's re-rendered pixels each belong to their own state: a camera, the point light's
position and the poses of the moving rigid objects. Instead of moving the scene to each state and
tracing there, every ray carries its state. The scene is split once (:func:`rigid_parts`, cached on
the scene) into its static part (every shape but the moving units', the same shape objects) and, per
moving unit, a copy of it at rest. Each ray is traced against the static part as it is and against
every copy after the inverse of its state's pose of that unit carries it into the unit's rest frame;
the nearest hit wins, and its point, normal and shading frame go back to world by that pose. The
shadow ray from the winning hit toward its state's light is tested against the static part and every
copy the same way, and the point light's BSDF * cosine * intensity / r^2 is evaluated at the hit (a
point light's exact direct light, as Mitsuba's emitter sampling gives it). Everything is evaluated by
one ``dr.eval``.

It equals moving the scene and tracing each state (tests/rrf/scene/test_interval_trace.py): a hit on
the static part is the same Mitsuba computation on the same ray; a hit on a moving unit differs by
float32 rounding (the moved scene's vertices are transformed, here the ray is).

Built for what the main job moves: a scene whose one emitter is its movable point light, without
instances (Mitsuba does not load a scene of shared shapes that holds one), and moving units that are
meshes (a built-in box, a mesh file, vertices set by ``LoadedScene.set_pose``).
:func:`unsupported` says why a scene or unit is not, and the caller keeps the per-state path.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rrf.scene.backend import is_vectorized, mitsuba_module
from rrf.scene.camera import Camera, check_pixels, primary_rays
from rrf.scene.gbuffer import (GBuffer, gbuffer_rows, object_index, shape_calls, vector_rows, zero_at_light,
                               zero_conductor_diffuse)
from rrf.scene.load import LoadedScene

_REST = np.eye(4)


class RigidParts(NamedTuple):
    """The scene split for :func:`trace_states`: ``static`` (a Mitsuba scene of every shape but the
    moving units'), ``units`` (the moving units' handles), ``copies`` (per unit a Mitsuba scene of its
    shapes at rest), ``copy_objects`` (per unit {registry id of a copy's shape: object index})."""

    static: object
    units: tuple
    copies: tuple
    copy_objects: tuple


class StateRows(NamedTuple):
    """One state's traced rows: G-buffer fields (n, 1, ...) in ``pixels`` order (sorted flat indices)
    and direct light (n, 3) float32 (what ``gbuffer.trace_rows`` and ``direct_rows`` give)."""

    gbuffer: GBuffer
    direct: np.ndarray
    pixels: np.ndarray


def unsupported(scene: LoadedScene, units) -> str | None:
    """Why :func:`trace_states` cannot trace ``scene`` with ``units`` (handles) moving, or None."""
    if not is_vectorized():
        return "a scalar Mitsuba variant"
    if scene.fixed_lights or scene.lit_beside or scene.point_lights:
        return "its lights are not one movable point light alone"
    if len(scene.mi_scene.emitters()) != 1:
        return "it has emitters beside its point light"
    if any(o.instance is not None for o in scene._objects):  # a scene dict of shared shapes cannot hold an instance
        return "it has instances (a static part would not load them)"
    for h in units:
        rest = scene._rest.get(h)
        if rest is None or rest[0] != "mesh" or any(scene._objects[k].instance is not None for k in scene._handles[h]):
            return f"moving object {h!r} is not a mesh"
    return None


def _mesh_copy(mi, shape, positions: np.ndarray, normals):
    """A new Mesh with ``shape``'s faces, texture coordinates and BSDF and the given vertices (f64)."""
    props = mi.Properties()
    props["bsdf"] = shape.bsdf()
    m = mi.Mesh(f"{shape.id()}-rest", shape.vertex_count(), shape.face_count(), props,
                normals is not None and shape.has_vertex_normals(), shape.has_vertex_texcoords())
    p = mi.traverse(m)
    p["vertex_positions"] = mi.Float(np.asarray(positions, np.float32).ravel())
    p["faces"] = shape.faces_buffer()
    if normals is not None and shape.has_vertex_normals():
        p["vertex_normals"] = mi.Float(np.asarray(normals, np.float32).ravel())
    if shape.has_vertex_texcoords():
        p["vertex_texcoords"] = shape.vertex_texcoords_buffer()
    p.update()
    return m


def _registry(mi, shape) -> int:
    import drjit as dr

    return int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))).ravel()[0])


def _mesh_stamp(shape):
    """What identifies a shape's current geometry: its vertex buffer's Dr.Jit variable (``set_pose``
    replaces it; an Embree scene built on the old one must not be used), None for other shapes."""
    mi = mitsuba_module()
    return shape.vertex_positions_buffer().index if isinstance(shape, mi.Mesh) else None


def rigid_parts(scene: LoadedScene, units) -> RigidParts:
    """The static part and the units' rest copies of ``scene``, cached on it per set of units and
    rebuilt when a static shape's geometry changed since (:func:`_mesh_stamp`). The static shapes are
    the scene's own objects (their ids stay the G-buffer's); the caller makes every unit off its
    rest pose a moving one, so the static part is the scene as every state sees it."""
    mi = mitsuba_module()
    units = tuple(sorted(units))
    outer = []
    for o in scene._objects:
        if o.handle not in units and all(o.outer is not s for s in outer):
            outer.append(o.outer)
    stamp = tuple(_mesh_stamp(s) for s in outer)
    cache = scene.__dict__.setdefault("_rigid_parts", {})
    if units in cache and cache[units][0] == stamp:
        return cache[units][1]
    static = mi.load_dict({"type": "scene", **{f"static_{k}": s for k, s in enumerate(outer)}})
    copies, tables = [], []
    for h in units:
        _, pos, nrm, _ = scene._rest[h]
        (k,) = scene._handles[h]
        m = _mesh_copy(mi, scene._objects[k].shape, pos, nrm)
        copies.append(mi.load_dict({"type": "scene", "rest": m}))
        tables.append({_registry(mi, m): k})
    parts = RigidParts(static, units, tuple(copies), tuple(tables))
    cache[units] = (stamp, parts)
    return parts


def state_poses(scene: LoadedScene, poses: dict) -> np.ndarray:
    """Every object's pose (K, 4, 4) in a state whose moving objects are at ``poses`` {object or
    unit id: (4, 4)} and every other object at rest (what ``motion.apply_state`` leaves the scene at)."""
    out = np.tile(_REST, (len(scene.object_ids), 1, 1))
    for oid, M in poses.items():
        if not scene.is_spot(oid):  # a spot light's pose moves no object
            out[scene._handles[scene.handle_of(oid)]] = np.asarray(M, np.float64).reshape(4, 4)
    return out


def moving_units(scene: LoadedScene, states) -> list:
    """The units a set of states moves: every unit named in a state's poses and every unit the
    scene holds off its rest pose now (a state that does not name it has it at rest); a spot light's
    pose is no unit's (the scene's emitters decide whether one launch serves it)."""
    named = {scene.handle_of(o) for _, _, poses in states for o in poses if not scene.is_spot(o)}
    off = {h for h, ks in scene._handles.items() if not np.array_equal(scene.poses[ks[0]], _REST)}
    return sorted(named | off)


def _columns(mi, cols: np.ndarray):
    """A column getter of an (C, N) float32 table, gathered from one flat buffer with an opaque stride
    (as ``gbuffer.ray_arrays``: a new ray count does not change the kernels)."""
    import drjit as dr

    n = cols.shape[1]
    buf = mi.Float(np.ascontiguousarray(cols, np.float32).ravel())
    idx = dr.arange(mi.UInt32, n)
    stride = dr.opaque(mi.UInt32, n)
    return lambda c: dr.gather(mi.Float, buf, idx + c * stride)


class _Frame(NamedTuple):
    """A rigid frame per ray in Dr.Jit: rotation rows R (3 x 3 Floats) and translation t (3 Floats),
    world = R @ local + t. None stands for world itself."""

    R: tuple
    t: tuple


def _rot(mi, R, v, transpose: bool):
    if transpose:
        return mi.Vector3f(*[R[0][i] * v[0] + R[1][i] * v[1] + R[2][i] * v[2] for i in range(3)])
    return mi.Vector3f(*[R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2] for i in range(3)])


def _move_ray(mi, ray, src: _Frame | None, dst: _Frame | None):
    """``ray`` (in ``src``'s frame) expressed in ``dst``'s (rigid: its length scale and maxt stay)."""
    o, d = ray.o, ray.d
    if src is not None:
        o = mi.Point3f(_rot(mi, src.R, o, False) + mi.Vector3f(*src.t))
        d = _rot(mi, src.R, d, False)
    if dst is not None:
        o = mi.Point3f(_rot(mi, dst.R, mi.Vector3f(o) - mi.Vector3f(*dst.t), True))
        d = _rot(mi, dst.R, d, True)
    return mi.Ray3f(o, d, ray.maxt, ray.time, ray.wavelengths)


def _pack(states, pixels_list, parts: RigidParts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(C, N) float32 per-ray columns, the rays' state index (N,) and their world directions (N, 3)
    float64 (the G-buffer's depth and ray direction are made from these): world origin, direction and
    light (9), then per unit its rest-frame origin, direction and light (9, float64 transforms then
    rounded) and its pose's rotation rows and translation (12). A state's rays share its camera's
    origin, light and poses: those columns are one value per state, written across its rays."""
    rays = [primary_rays(cam, px)[1] for (cam, _, _), px in zip(states, pixels_list)]
    n = sum(len(d) for d in rays)
    cols = np.empty((9 + 21 * len(parts.units), n), np.float32)
    which = np.empty(n, np.int64)
    lo = 0
    for k, ((cam, light, poses), d) in enumerate(zip(states, rays)):
        sl = slice(lo, lo + len(d))
        o, L = np.asarray(cam.origin, np.float64).reshape(3), np.asarray(light, np.float64).reshape(3)
        cols[0:3, sl], cols[3:6, sl], cols[6:9, sl] = o[:, None], d.T, L[:, None]
        for u, h in enumerate(parts.units):
            M = np.asarray(poses.get(h, _REST), np.float64)
            R, t = M[:3, :3], M[:3, 3]
            b = 9 + 21 * u
            cols[b:b + 3, sl] = (R.T @ (o - t))[:, None]
            cols[b + 3:b + 6, sl] = (d @ R).T
            cols[b + 6:b + 9, sl] = (R.T @ (L - t))[:, None]
            cols[b + 9:b + 18, sl], cols[b + 18:b + 21, sl] = R.reshape(9, 1), t[:, None]
        which[sl] = k
        lo += len(d)
    return cols, which, np.concatenate(rays) if rays else np.zeros((0, 3))


def _launch(mi, scene: LoadedScene, parts: RigidParts, col):
    """The Dr.Jit side: each part's hit (the static part's, each copy's in its rest frame), the nearest
    one's G-buffer values and direct light (its shadow ray, spawned in its own frame, tested against
    the static part in world and each copy in its rest frame: 1 + units intersections and tests)."""
    import drjit as dr

    vec = lambda c: mi.Vector3f(col(c), col(c + 1), col(c + 2))  # noqa: E731
    frames = [None] + [_Frame(tuple(tuple(col(9 + 21 * u + 9 + 3 * r + j) for j in range(3)) for r in range(3)),
                              tuple(col(9 + 21 * u + 18 + j) for j in range(3))) for u in range(len(parts.units))]
    scenes = [parts.static, *parts.copies]
    base = [0] + [9 + 21 * u for u in range(len(parts.units))]
    rays = [mi.Ray3f(mi.Point3f(vec(b)), vec(b + 3)) for b in base]
    lights = [mi.Point3f(vec(b + 6)) for b in base]
    hits = [s.ray_intersect(r) for s, r in zip(scenes, rays)]
    best_t = mi.Float(dr.inf)
    which = mi.UInt32(len(scenes))  # no hit
    for a, si in enumerate(hits):  # the first of equal distances wins (the static part)
        nearer = si.is_valid() & (si.t < best_t)
        best_t = dr.select(nearer, si.t, best_t)
        which = dr.select(nearer, mi.UInt32(a), which)
    ctx = mi.BSDFContext()
    intensity = mi.Color3f(*[float(v) for v in scene.light_intensity])
    out = shadows = world_shadow = None
    for a, (si, ray, light) in enumerate(zip(hits, rays, lights)):
        mine = which == a
        bsdf = si.bsdf(ray)
        to = light - si.p
        dist2 = dr.squared_norm(to)
        f = bsdf.eval(ctx, si, si.to_local(to / dr.sqrt(dist2)), mine)
        shadow = si.spawn_ray_to(light)  # in this part's frame
        in_world = shadow if frames[a] is None else _move_ray(mi, shadow, frames[a], None)
        p, n = si.p, si.sh_frame.n
        if frames[a] is not None:
            p = mi.Point3f(_rot(mi, frames[a].R, p, False) + mi.Vector3f(*frames[a].t))
            n = _rot(mi, frames[a].R, n, False)
        vals = (p, n, si.t, bsdf.eval_diffuse_reflectance(si, mine), dr.reinterpret_array(mi.UInt32, si.shape),
                dr.reinterpret_array(mi.UInt32, si.instance), f * intensity / dist2)
        out = vals if out is None else tuple(dr.select(mine, v, w) for v, w in zip(vals, out))
        world_shadow = in_world if world_shadow is None else dr.select(mine, in_world, world_shadow)
        shadows = [shadow] if shadows is None else shadows + [shadow]
    seen = which < len(scenes)
    for b, other in enumerate(scenes):  # the winner's own shadow ray where it is this part's, else carried there
        r = world_shadow if frames[b] is None else dr.select(which == b, shadows[b], _move_ray(mi, world_shadow, None, frames[b]))
        seen = seen & ~other.ray_test(r, seen)
    return which, (*out[:-1], dr.select(seen, out[-1], 0.0))


def trace_states(scene: LoadedScene, states, pixels_list) -> list[StateRows]:
    """The G-buffer rows and direct light of ``pixels_list[k]`` (flat indices) at ``states[k]`` =
    (camera, light position (3,), {unit handle: pose (4, 4)}; a unit not named is at rest), all
    states in one launch; the scene does not move. Units named in any state are the moving ones.
    ValueError (one line) for what :func:`unsupported` refuses."""
    mi = mitsuba_module()
    import drjit as dr

    states = [(cam, np.asarray(light, np.float64), {scene.handle_of(o): M for o, M in poses.items()})
              for cam, light, poses in states]
    units = moving_units(scene, states)
    why = unsupported(scene, units)
    if why is not None:
        raise ValueError(f"interval trace of scene {scene.name}: {why}")
    pixels_list = [check_pixels(cam, px) for (cam, _, _), px in zip(states, pixels_list)]
    parts = rigid_parts(scene, units)
    cols, state_of, dirs = _pack(states, pixels_list, parts)
    if cols.shape[1] == 0:
        return [_empty(scene, cam, px) for (cam, _, _), px in zip(states, pixels_list)]
    with shape_calls(scene):
        which_d, (p, n, t, diffuse, reg, inst, direct) = _launch(mi, scene, parts, _columns(mi, cols))
        dr.eval(which_d, p, n, t, diffuse, reg, inst, direct)
    which = np.array(which_d, np.int64).ravel()
    valid = which < len(parts.copies) + 1
    reg_np, inst_np = np.array(reg, np.int64).ravel(), np.array(inst, np.int64).ravel()
    oid = object_index(scene, reg_np, valid & (which == 0), inst_np)
    for u, table in enumerate(parts.copy_objects):  # a copy's shapes' registry ids to object indices
        on = which == u + 1
        keys = np.array(sorted(table), np.int64)
        oid[on] = np.array([table[k] for k in keys], np.int64)[np.searchsorted(keys, reg_np[on])]
    cols_d = dict(pos=vector_rows(p, np.float32), nrm=vector_rows(n, np.float32), t=np.array(t, np.float64).ravel(),
                  diffuse=zero_conductor_diffuse(scene, vector_rows(diffuse, np.float32), oid),
                  direct=vector_rows(direct, np.float32))
    return [_state_rows(scene, cam, light, px, state_of == k, valid, oid, cols_d, dirs)
            for k, ((cam, light, _), px) in enumerate(zip(states, pixels_list))]


def _state_rows(scene, cam: Camera, light, pixels, sel, valid, oid, cols: dict, dirs) -> StateRows:
    """One state's rows out of the launch's (``sel`` its rays), post-processed as ``gbuffer`` does."""
    v = valid[sel]
    rows = gbuffer_rows(scene, cam, v, cols["pos"][sel], cols["nrm"][sel], cols["t"][sel], cols["diffuse"][sel], oid[sel],
                        dirs[sel])
    direct = cols["direct"][sel].copy()
    direct[~v] = 0.0
    zero_at_light(direct, rows["position"], light)
    return StateRows(GBuffer(**{k: a[:, None] for k, a in rows.items()}), direct, pixels)


def _empty(scene, cam, pixels) -> StateRows:
    e = np.zeros(0, np.float64)
    rows = gbuffer_rows(scene, cam, np.zeros(0, bool), np.zeros((0, 3)), np.zeros((0, 3)), e, np.zeros((0, 3)),
                        np.zeros(0, np.int64), np.zeros((0, 3)))
    return StateRows(GBuffer(**{k: a[:, None] for k, a in rows.items()}), np.zeros((0, 3), np.float32), pixels)
