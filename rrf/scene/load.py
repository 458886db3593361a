"""Loaded scenes: per-object identity, rigid object motion, and the scene's lights.

Scenes load with ``optimize=False`` so meshes sharing a BSDF keep their own ids. Objects move by a
rigid 4x4 world transform applied on top of their rest pose (``pose`` = identity at load); the one
movable point light (a light box; other emitters stay fixed; several point lights: the first carries
a unit light, rrf.scene.point_lights) moves by setting its position. Neither
reloads the scene. Without a light box every emitter stays fixed (rrf.scene.lights).
"""
from __future__ import annotations

import os
import re
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rrf.scene.backend import mitsuba_module
from rrf.scene.materials import UnsupportedBSDF, describe_shared
from rrf.scene.library import BUILDERS, SceneDefaults
from rrf.scene.extent import length_unit
from rrf.scene.lights import (DEFAULT_DIRECT_SPP, DEFAULT_ENVIRONMENT_SPP, DEFAULT_PENUMBRA_SPP, FIXED_LIGHTS_POSITION, describe_lights,
                              point_light_key, with_movable_point)
from rrf.scene.point_lights import several_points, switch_to_carrier, training_region, xml_positions
from rrf.scene.portals import declare_portals
from rrf.scene.row_products import matmul
from rrf.scene.sidecar import xml_boxes
from rrf.scene.spot_lights import move_spot, spot_rests, written_keys as spot_keys
from rrf.scene.xml_files import referenced_files, xml_fingerprint  # noqa: F401  (referenced_files re-exported)
from rrf.scene.validation import (SceneError, check_meshes, mesh_file_problem,  # noqa: F401  (SceneError, validate_box re-exported)
                                  validate_box)


@dataclass
class LoadedScene:
    """A Mitsuba scene plus what the RRF needs to know about it.

    object_ids[k] is the name of object k; specular[k], roughness[k], glossy[k], has_diffuse[k] its
    material (one_sided[k]: its BSDF has no back side); the G-buffer's object id channel indexes these lists (-1 for background). An object is
    a shape of the scene, or a shape inside the ``shapegroup`` of an ``instance``: the instance's id
    when its group holds one shape, ``INSTANCE/SHAPE`` for each shape of a larger group. A ray hit
    maps to object k by (instance_ids[k], registry_ids[k]) = (the hit's si.instance, si.shape).
    Objects move rigidly by ``set_pose``: a shape by its id, an instance (all its shapes at once)
    by its id or the id of any of its shapes.
    """

    name: str
    mi_scene: object
    object_ids: list
    registry_ids: np.ndarray  # (K,) Dr.Jit registry id of each object's shape (si.shape), for G-buffer ids
    specular: np.ndarray  # (K, 3)
    roughness: np.ndarray  # (K,)
    glossy: np.ndarray  # (K,) bool
    light_intensity: np.ndarray  # (3,) W/sr
    light_box: np.ndarray
    camera_box: np.ndarray
    target_box: np.ndarray
    defaults: SceneDefaults
    fingerprint: str
    _params: object = None
    _rest: dict = None
    poses: np.ndarray = None  # (K, 4, 4) current rigid transforms relative to the rest pose
    light_position: np.ndarray = None
    instance_ids: np.ndarray = None  # (K,) registry id of the object's instance (si.instance), 0 if none
    has_diffuse: np.ndarray = None  # (K,) bool: False for conductors (no diffuse albedo)
    # (K,) bool: the object's BSDF has no back side (Mitsuba's BSDFFlags.BackSide unset): seen from
    # below its shading hemisphere it reflects nothing, direct or indirect (rrf.scene.gbuffer.faces_away)
    one_sided: np.ndarray = None
    _objects: list = field(default=None, repr=False)  # SceneObject per object
    _handles: dict = field(default=None, repr=False)  # movable unit (shape or instance id) -> object indices
    movable: dict = None  # declared movable objects: object id -> rrf.scene.poses.MovableRange (None/{}: static)
    # every emitter (rrf.scene.lights.SceneLight); fixed lights: the light box is the single point
    # FIXED_LIGHTS_POSITION, the light position stays there and the model gets no light input
    lights: tuple = ()
    direct_spp: int = DEFAULT_DIRECT_SPP  # shadow samples per pixel of each area light
    environment_spp: int = DEFAULT_ENVIRONMENT_SPP  # samples per pixel of each environment or constant emitter
    penumbra_spp: int = DEFAULT_PENUMBRA_SPP  # more of a polygonal area light's where the first disagree
    point_lights: tuple = ()  # several point lights under a light box: rrf.scene.point_lights.PointLightSpec each
    lights_on: tuple = None  # (L, C) while every point light is on (rrf.scene.point_lights.lights_on), else None
    portals: tuple = ()  # the openings an environment light is sampled through: rrf.scene.portals.Portal each
    spots: dict = None  # spot emitters by id: rrf.scene.spot_lights.SpotRest each (movable when declared)
    spot_poses: dict = None  # spot id -> (4, 4) current rigid transform relative to its rest pose

    @property
    def lit_beside(self) -> bool:
        """True when fixed emitters light the scene beside its movable point light: its direct
        light is every emitter's (rrf.scene.lights.fixed_direct), and it renders one light position."""
        return not self.fixed_lights and any(light.kind != "point" for light in self.lights)

    @property
    def fixed_lights(self) -> bool:
        """True when no light moves by a light position (no light box): the file's emitters render
        as placed (an area light on a declared movable shape moves with that shape's pose)."""
        return not self.point_lights and not any(light.movable and light.kind == "point" for light in self.lights)

    @property
    def bbox(self) -> np.ndarray:
        """(2, 3) world bounding box of all shapes."""
        bb = self.mi_scene.bbox()
        return np.array([np.array(bb.min, np.float64).ravel(), np.array(bb.max, np.float64).ravel()])

    @property
    def all_diffuse(self) -> bool:
        return not bool(self.glossy.any())

    def object_index(self, object_id: str) -> int:
        if object_id not in self.object_ids:
            raise SceneError(f"scene {self.name} has no object {object_id!r} (objects: {', '.join(self.object_ids)})")
        return self.object_ids.index(object_id)

    def handle_of(self, object_id: str) -> str:
        """The movable unit of ``object_id``: itself, or its instance's id (also accepted as is)."""
        if object_id in self._handles:
            return object_id
        return self._objects[self.object_index(object_id)].handle

    def object_bbox(self, object_id: str) -> np.ndarray:
        """(2, 3) current world bounding box of the movable unit of ``object_id`` (a shape, or the
        whole instance)."""
        bb = self._objects[self._handles[self.handle_of(object_id)][0]].outer.bbox()
        return np.array([np.array(bb.min, np.float64).ravel(), np.array(bb.max, np.float64).ravel()])

    def set_light(self, position, intensity=None) -> None:
        """Move the point light (world position) and optionally change its intensity (W/sr RGB)."""
        mi = mitsuba_module()
        pos = np.asarray(position, np.float64).reshape(3)
        if not np.isfinite(pos).all():
            raise SceneError(f"light position must be finite, got {pos.tolist()}")
        if np.array_equal(pos, self.light_position) and (
                intensity is None or np.array_equal(np.asarray(intensity, np.float64).reshape(3), self.light_intensity)):
            return  # already there: no scene update (a renderer sets the light per frame and puts it back)
        if self.fixed_lights:
            raise SceneError(f"scene {self.name} has no movable light (its lights stay as the file places them; "
                             f"give scene.light_box for a scene whose one emitter is a point light): "
                             f"it cannot be lit from {pos.tolist()}")
        key = self._light_key
        vec = mi.variant().startswith("llvm")
        p = mi.Point3f(*[float(v) for v in pos])
        if vec:
            import drjit as dr

            dr.make_opaque(p)  # an opaque value: moving the light does not recompile kernels
        self._params[key + ".position"] = p
        if intensity is not None:
            inten = np.asarray(intensity, np.float64).reshape(3)
            c = mi.Color3f(*[float(v) for v in inten])
            if vec:
                dr.make_opaque(c)
            self._params[key + ".intensity.value"] = c
            self.light_intensity = inten
        self._params.update()
        self.light_position = pos

    def set_pose(self, object_id: str, transform) -> None:
        """Place object ``object_id`` at rigid world transform ``transform`` (4x4) times its rest pose.

        An instance moves as one: its id, or the id of any of its shapes, moves all of them. A spot
        emitter's id (not an object's) moves that light (rrf.scene.spot_lights)."""
        M = np.asarray(transform, np.float64).reshape(4, 4)
        if not np.isfinite(M).all():
            raise SceneError(f"pose of {object_id} must be finite")
        if self.is_spot(object_id):
            return move_spot(self, object_id, M)
        handle = self.handle_of(object_id)
        mi = mitsuba_module()
        if handle not in self._rest:
            raise SceneError(f"object {object_id} of scene {self.name} has no transform or vertices to move")
        rest = self._rest[handle]
        prefix = rest[-1]  # its key in the scene parameters (unnamed XML shapes: object_<address>)
        if rest[0] == "mesh":
            _, pos, nrm, _ = rest
            p = matmul(pos, M[:3, :3].T) + M[:3, 3]
            buf = type(self._params[f"{prefix}.vertex_positions"])  # mi.Float, or an ArrayXf in scalar variants
            self._params[f"{prefix}.vertex_positions"] = buf(p.astype(np.float32).ravel())
            if nrm is not None:
                n = matmul(nrm, np.linalg.inv(M[:3, :3]))
                n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
                self._params[f"{prefix}.vertex_normals"] = buf(n.astype(np.float32).ravel())
        else:
            _, T0, _ = rest
            self._params[f"{prefix}.to_world"] = _placed_transform(mi, M @ T0)
        self._params.update()
        self.poses[self._handles[handle]] = M

    def reset_poses(self) -> None:
        for handle, ks in self._handles.items():
            if not np.allclose(self.poses[ks[0]], np.eye(4)):
                self.set_pose(handle, np.eye(4))
        for sid in self.spot_poses or {}:
            self.set_pose(sid, np.eye(4))

    def is_spot(self, unit_id: str) -> bool:
        """True when ``unit_id`` names a spot emitter and no object."""
        return unit_id in (self.spots or {}) and unit_id not in self._handles and unit_id not in self.object_ids

    def transform_of(self, unit_id: str) -> np.ndarray:
        """(4, 4) current rigid transform of an object's movable unit or a spot, from its rest pose (a copy)."""
        if self.is_spot(unit_id):
            return np.array(self.spot_poses[unit_id])
        return np.array(self.poses[self._handles[self.handle_of(unit_id)][0]])


def _placed_transform(mi, M: np.ndarray):
    """A shape's ``to_world`` (4, 4) for the scene parameters; in the vectorised variant an opaque
    value, so a moving shape (a movable area light's rectangle) recompiles no kernel that reads it."""
    if not mi.variant().startswith("llvm"):
        return mi.ScalarTransform4f(M.tolist())
    import drjit as dr

    t = mi.Transform4f(M.tolist())
    dr.make_opaque(t)
    return t


@dataclass
class SceneObject:
    """One shaded object: ``outer`` is the shape in scene.shapes() (a plain shape or an instance),
    ``shape`` the shape a ray reports as si.shape (the same, or the member of the instance's group)."""

    object_id: str
    handle: str  # the movable unit: the shape's id, or the instance's id
    outer: object
    shape: object
    instance: object  # the instance, or None
    shape_reg: int
    instance_reg: int
    specular: np.ndarray
    roughness: float
    glossy: bool
    has_diffuse: bool
    one_sided: bool = False  # its BSDF has no back side (LoadedScene.one_sided)


def _registry_id(mi, shape, fallback: int) -> int:
    if mi.variant().startswith("llvm"):
        import drjit as dr

        return int(np.array(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))).ravel()[0])
    return fallback  # scalar variants: the G-buffer compares shape objects instead


def _group_members(inst, source: str, iid: str, groups: dict) -> list:
    """The shapes of an instance's shapegroup, in the scene parameters' order, as (name, shape);
    ``groups`` is :func:`_group_index` of the scene parameters."""
    m = re.search(r'ShapeGroup\[\s*name = "([^"]*)"', str(inst))
    if m is None or not m.group(1):
        raise SceneError(f"{source}: cannot tell which shapegroup instance {iid!r} places (give the shapegroup an id)")
    members = groups.get(m.group(1), [])
    if not members:
        raise SceneError(f"{source}: instance {iid!r} places shapegroup {m.group(1)!r}, which holds no shape")
    return members


def _group_index(params) -> dict:
    """{shapegroup name: its shapes as (name, shape) in the scene parameters' order}: one pass over
    the parameters for all instances (a pass per instance would grow with instances x parameters).
    A key ``GROUP.NAME.PARAM`` of a shape node names a member (NAME without a dot); a key of a
    nested object's parameter (a BSDF's texture, ...) has a node that is not a shape."""
    groups: dict = {}
    seen: set = set()
    for key, (_, _, node, _) in params.properties.items():
        parts = key.rsplit(".", 2)
        if len(parts) != 3 or node is None or not hasattr(node, "bsdf") or node.class_name() == "Instance":
            continue
        members = groups.setdefault(parts[0], [])
        if (parts[0], node) not in seen:
            seen.add((parts[0], node))
            members.append((node.id() or parts[1], node))
    return groups


def _object_table(scene, params, source: str) -> list:
    """Every shaded object of a loaded scene as (name, handle, outer, shape, instance, shape registry
    id, instance registry id), in the order of scene.shapes() (a group's shapes in its order)."""
    mi = mitsuba_module()
    objects, groups = [], None
    for k, sh in enumerate(scene.shapes()):
        oid = sh.id() or f"shape_{k}"
        if sh.class_name() == "Instance":
            groups = _group_index(params) if groups is None else groups
            members = _group_members(sh, source, oid, groups)
            for mid, member in members:
                name = oid if len(members) == 1 else f"{oid}/{mid}"
                objects.append((name, oid, sh, member, sh, _registry_id(mi, member, 1 << 30 | len(objects)),
                                _registry_id(mi, sh, k + 1)))
        else:
            objects.append((oid, oid, sh, sh, None, _registry_id(mi, sh, k + 1), 0))
    return objects


def _scene_objects(table: list, source: str) -> list:
    """The SceneObject of each row of :func:`_object_table`, with its material attributes (each
    BSDF described once, however many shapes share it).

    Raises SceneError naming the shape and its BSDF type for a BSDF the attributes cannot describe."""
    mi = mitsuba_module()
    out, described = [], {}
    for name, handle, outer, shape, inst, sreg, ireg in table:
        bsdf = shape.bsdf()
        try:
            spec, rough, glossy, diffuse = describe_shared(bsdf, mi, described)
        except UnsupportedBSDF as exc:
            raise SceneError(f"{source}: shape {name!r} has BSDF {exc}; refused") from None
        one_sided = not (bsdf.flags() & mi.BSDFFlags.BackSide)
        out.append(SceneObject(name, handle, outer, shape, inst, sreg, ireg, spec, rough, glossy, diffuse, one_sided))
    return out


def _keep_written(params, light_key: str | None, rest: dict, spots: dict) -> None:
    """Reduce the scene parameters to those ``set_light`` and ``set_pose`` write (the light's
    position and intensity, each movable unit's vertices and normals or transform): Mitsuba's
    ``SceneParameters.update`` schedules every parameter it holds on each call, and every I-frame and
    every re-rendered B-frame calls it. Every spot emitter's ``to_world`` is kept (one may be declared movable)."""
    keys = [] if light_key is None else [f"{light_key}.position", f"{light_key}.intensity.value"]
    keys += spot_keys(spots)
    for entry in rest.values():
        prefix = entry[-1]
        if entry[0] == "mesh":
            keys += [f"{prefix}.vertex_positions"] + ([f"{prefix}.vertex_normals"] if entry[2] is not None else [])
        else:
            keys.append(f"{prefix}.to_world")
    params.update()  # settles the reads made while loading (each read registers its key for the next update)
    wanted = set(keys)  # what SceneParameters.keep([re.escape(k) + "$", ...]) keeps, without a regex per key per parameter
    params.properties = {k: v for k, v in params.properties.items() if k in wanted}


def _shape_param_prefix(params, shape, oid: str, unnamed: dict) -> str:
    """The key prefix of ``shape`` in the scene parameters: its id, or for an unnamed shape the
    name Mitsuba made up for it (``object_<address>``), looked up in ``unnamed`` ({shape: prefix},
    filled by one pass over the parameters the first time a shape needs it)."""
    if f"{oid}.to_world" in params.keys() or f"{oid}.vertex_positions" in params.keys():
        return oid
    if not unnamed:
        for key, (_, _, node, _) in params.properties.items():
            if node is not None and (key.endswith(".to_world") or key.endswith(".vertex_positions")):
                unnamed.setdefault(node, key.rsplit(".", 1)[0])
        unnamed.setdefault(None, None)  # filled: an empty scan is not repeated
    return unnamed.get(shape, oid)


class _Source(NamedTuple):
    """A scene as loaded, before its objects are read: the Mitsuba scene, its validated boxes (2, 3)
    each, its defaults, its fingerprint and the name its error messages use."""

    scene: object
    light_box: np.ndarray
    camera_box: np.ndarray
    target_box: np.ndarray
    defaults: SceneDefaults
    fingerprint: str
    source: str
    lights: tuple = ()
    several_points: bool = False  # several point emitters under the light box (rrf.scene.point_lights)
    light_boxes: dict = None  # {id: (2, 3)} the movable point lights' own boxes (rrf.scene.point_lights)


def _load_xml(mi, path: str | None, light_box, camera_box, target_box, clock, movable_lights=None,
              light_boxes=None) -> _Source:
    """A Mitsuba 3 XML file with its boxes; its defaults put the light and camera at their boxes'
    centres looking at the target box's centre. ``light_boxes`` {id: box}: movable point lights with
    boxes of their own, trained over the region holding them (rrf.scene.point_lights.training_region).
    ``clock`` (:class:`_Stages`) times Mitsuba's load and the fingerprint."""
    if not path:
        raise SceneError("scene=xml needs scene.path=FILE.xml")
    if not os.path.isfile(path):
        raise SceneError(f"scene.path: no such file {path}")
    light_box, camera_box, target_box, light_boxes = xml_boxes(path, light_box, camera_box, target_box, light_boxes)
    try:
        scene = mi.load_file(str(path), optimize=False)
    except Exception as exc:
        msg = " ".join(str(exc).split())
        if "invalid vertex" in msg:
            _refuse_bad_mesh_file(mi, path)
        raise SceneError(f"scene.path {path}: not a loadable Mitsuba scene: {msg[:300]}") from None
    clock.mark("mitsuba_load")
    cb, tb = (validate_box(n, b) for n, b in (("scene.camera_box", camera_box), ("scene.target_box", target_box)))
    if light_boxes:  # the training lights' region holds every light's box and every fixed light
        positions = xml_positions(mi, scene)
        light_box, light_boxes = training_region(path, light_box, dict(light_boxes), positions, list(movable_lights or []))
        movable_lights = [n for n in positions if n in light_boxes or n in (movable_lights or [])]
    if light_box is None and movable_lights:
        raise SceneError(f"{path}: scene.movable_lights={list(movable_lights)} needs scene.light_box (the box the "
                         f"RRF's point light is trained in)")
    if light_box is None:  # the scene's own lights, fixed
        lights = describe_lights(scene, path)
        lb = np.tile(np.asarray(FIXED_LIGHTS_POSITION, np.float64), (2, 1))
    else:
        lb = validate_box("scene.light_box", light_box)
        lights = several_points(scene, path, movable_lights) or with_movable_point(scene, path)
    defaults = SceneDefaults(
        light_box=lb.tolist(), camera_box=cb.tolist(), target_box=tb.tolist(),
        light=lb.mean(0).tolist(), light_intensity=[1.0, 1.0, 1.0],
        camera_origin=cb.mean(0).tolist(), camera_target=tb.mean(0).tolist(),
    )
    fingerprint = xml_fingerprint(path)
    clock.mark("fingerprint")
    return _Source(scene, lb, cb, tb, defaults, fingerprint, path, lights, light_box is not None and len(lights) > 1
                   and all(lt.kind == "point" for lt in lights), light_boxes)


def _load_builtin(mi, name: str, light_box, camera_box, target_box, clock) -> _Source:
    """A built-in scene (rrf.scene.library); boxes not given are its own."""
    if name not in BUILDERS:
        raise SceneError(f"unknown scene {name!r}; choose one of {', '.join(BUILDERS)} or xml")
    d, defaults = BUILDERS[name](mi)
    scene = mi.load_dict(d, optimize=False)
    clock.mark("mitsuba_load")
    lights = with_movable_point(scene, name)
    lb = validate_box("scene.light_box", light_box if light_box is not None else defaults.light_box)
    cb = validate_box("scene.camera_box", camera_box if camera_box is not None else defaults.camera_box)
    tb = validate_box("scene.target_box", target_box if target_box is not None else defaults.target_box)
    fingerprint = f"builtin:{name}:{defaults.version}"  # v3, or a generated scene's hash (library.SceneDefaults)
    return _Source(scene, lb, cb, tb, defaults, fingerprint, name, lights)


def _rest_poses(params, objects: list) -> tuple[dict, dict]:
    """(rest, handles): each movable unit's rest state, ("mesh", positions, normals or None, key) or
    ("to_world", 4x4, key) with ``key`` its scene-parameter prefix, and its object indices."""
    rest, handles, unnamed = {}, {}, {}
    for k, o in enumerate(objects):
        handles.setdefault(o.handle, []).append(k)
        if o.handle in rest:
            continue
        key = _shape_param_prefix(params, o.outer, o.handle, unnamed)
        if o.instance is None and f"{key}.vertex_positions" in params.keys():
            pos = np.array(params[f"{key}.vertex_positions"], np.float64).reshape(-1, 3)
            nkey = f"{key}.vertex_normals"
            nrm = np.array(params[nkey], np.float64).reshape(-1, 3) if nkey in params.keys() and len(np.array(params[nkey])) else None
            rest[o.handle] = ("mesh", pos, nrm, key)
        elif f"{key}.to_world" in params.keys():
            rest[o.handle] = ("to_world", np.array(params[f"{key}.to_world"].matrix, np.float64).reshape(4, 4), key)
    return rest, handles


_WARNED: set = set()  # the zero-area warnings printed: once per scene and process


def _check_meshes(mi, objects: list, source: str) -> None:
    """Refuse a mesh whose hits would have an undefined G-buffer normal, warn once about zero-area
    triangles (``rrf.scene.validation.check_meshes``). Each shape is read once however many
    instances place it."""
    seen, meshes = set(), []
    for o in objects:
        sh = o.shape
        if sh in seen or not isinstance(sh, mi.Mesh):
            continue
        seen.add(sh)
        nrm = np.array(sh.vertex_normals_buffer(), np.float64) if sh.has_vertex_normals() else None
        meshes.append((o.object_id, np.array(sh.vertex_positions_buffer(), np.float64),
                       np.array(sh.faces_buffer(), np.int64), nrm))
    msg = check_meshes(source, meshes)
    if msg is not None and msg not in _WARNED:
        _WARNED.add(msg)
        print(f"warning: {msg}", file=sys.stderr)


def _refuse_bad_mesh_file(mi, path: str) -> None:
    """Mitsuba refused a mesh file of ``path`` for invalid vertex data: raise SceneError naming the
    shape (its id), its file and how many of its vertices are bad, read from the file itself."""
    state = mi.parser.parse_file(mi.parser.ParserConfig(mi.variant()), str(path))
    resolver = mi.FileResolver(mi.file_resolver())
    resolver.prepend(os.path.dirname(os.path.abspath(path)))
    for node in state.nodes:
        if node.props.plugin_name() not in ("ply", "obj") or "filename" not in node.props:
            continue
        name = str(node.props["filename"])
        problem = mesh_file_problem(str(resolver.resolve(name)))
        if problem is not None:
            raise SceneError(f"scene.path {path}: shape {node.props.id() or '(unnamed)'!r} ({name}) has {problem}; refused")


class _Stages:
    """Seconds per stage of one load, added into ``out`` (a dict, or None: not recorded)."""

    def __init__(self, out: dict | None):
        self.out, self.t = out, time.perf_counter()

    def mark(self, stage: str) -> None:
        now = time.perf_counter()
        if self.out is not None:
            self.out[stage] = self.out.get(stage, 0.0) + now - self.t
        self.t = now


def _read_objects(mi, scene, params, source: str, clock) -> tuple[list, list]:
    """The scene's objects (SceneObject each, meshes checked) and their ids; SceneError (one line)
    for an id that occurs twice."""
    table = _object_table(scene, params, source)
    clock.mark("object_table")
    objects = _scene_objects(table, source)
    clock.mark("attributes")
    _check_meshes(mi, objects, source)
    clock.mark("meshes")
    object_ids = [o.object_id for o in objects]
    if len(set(object_ids)) != len(object_ids):
        dup = sorted(i for i, c in Counter(object_ids).items() if c > 1)
        raise SceneError(f"{source}: object ids {dup} occur more than once")
    return objects, object_ids


def load_scene(name: str, path: str | None = None, light_box=None, camera_box=None, target_box=None,
               stages: dict | None = None, movable_lights=None, portals=None, light_boxes=None) -> LoadedScene:
    """Load a built-in scene by name, or ``name='xml'`` with ``path`` to a Mitsuba 3 XML file.

    Boxes given here override a built-in scene's; an XML scene takes those not given from its
    sidecar ``FILE.boxes.json`` (rrf.scene.sidecar.read_boxes_sidecar) and needs the camera and target boxes;
    without a light box its emitters stay fixed (rrf.scene.lights). Raises SceneError with a one-line
    message for an unknown name, a missing or malformed file, a light box in a scene without a point
    emitter or with several beside other emitters or outside the box, an emitter that cannot be modelled, bad boxes, or a mesh whose G-buffer
    would be undefined (:func:`_check_meshes`). ``movable_lights``: ids of the point lights a frame
    moves and ``light_boxes`` {id: box} those with boxes of their own (rrf.scene.point_lights; None: an
    XML scene's sidecar's). ``portals``: rectangles an environment light is sampled through
    (rrf.scene.portals.declare_portals; None: an XML scene's sidecar's, []: none).
    ``stages``: a dict that gets the seconds of each stage (mitsuba_load, fingerprint, object_table,
    attributes, meshes, parameters).
    """
    mi = mitsuba_module()
    clock = _Stages(stages)
    if name == "xml":
        src = _load_xml(mi, path, light_box, camera_box, target_box, clock, movable_lights, light_boxes)
    elif movable_lights or light_boxes:
        raise SceneError(f"scene.movable_lights is for XML scenes with several point lights (scene.light_boxes too); {name} has one")
    else:
        src = _load_builtin(mi, name, light_box, camera_box, target_box, clock)
    scene = src.scene
    params = mi.traverse(scene)
    fixed = not src.several_points and not any(light.movable and light.kind == "point" for light in src.lights)
    points = ()
    if src.several_points:  # the first point light carries the unit light, the others off (rrf.scene.point_lights)
        light_key, points = switch_to_carrier(mi, params, scene, src.lights, src.light_box, src.source, src.light_boxes)
    else:
        light_key = None if fixed else point_light_key(params)
    objects, object_ids = _read_objects(mi, scene, params, src.source, clock)
    rest, handles = _rest_poses(params, objects)
    if fixed:
        intensity, position = np.ones(3), np.asarray(FIXED_LIGHTS_POSITION, np.float64)
    else:
        intensity = np.array(params[light_key + ".intensity.value"], np.float64).ravel()
        position = np.array(params[light_key + ".position"], np.float64).ravel()
    _keep_written(params, light_key, rest, spots := spot_rests(scene, params))  # spots read before the reduction
    ls = LoadedScene(
        name=name if name != "xml" else os.path.splitext(os.path.basename(path))[0],
        mi_scene=scene,
        object_ids=object_ids,
        registry_ids=np.asarray([o.shape_reg for o in objects], np.int64),
        specular=np.asarray([o.specular for o in objects], np.float64).reshape(-1, 3),
        roughness=np.asarray([o.roughness for o in objects], np.float64),
        glossy=np.asarray([o.glossy for o in objects], bool),
        light_intensity=np.resize(intensity, 3),
        light_box=src.light_box,
        camera_box=src.camera_box,
        target_box=src.target_box,
        defaults=src.defaults,
        fingerprint=src.fingerprint,
        _params=params,
        _rest=rest,
        poses=np.tile(np.eye(4), (len(objects), 1, 1)),
        light_position=position,
        instance_ids=np.asarray([o.instance_reg for o in objects], np.int64),
        has_diffuse=np.asarray([o.has_diffuse for o in objects], bool),
        one_sided=np.asarray([o.one_sided for o in objects], bool),
        _objects=objects,
        _handles=handles,
        lights=src.lights,
        point_lights=points,
        spots=spots, spot_poses={sid: np.eye(4) for sid in spots},
    )
    ls._light_key = light_key
    length_unit(ls)  # measured here, with every object at rest (rrf.scene.extent); later poses keep it
    ls.portals = declare_portals(ls, portals, path if name == "xml" else None)
    clock.mark("parameters")
    return ls
