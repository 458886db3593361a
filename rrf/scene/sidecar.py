"""An XML scene's sidecar ``FILE.boxes.json``: its light, camera and target boxes, the point lights'
own boxes and the camera's fov range, and how they combine with the boxes given on the command line.
World units; SceneError (one line) for a malformed sidecar."""
from __future__ import annotations

import json
import os

from rrf.scene.validation import SceneError, check_fov_range, validate_box

BOX_KEYS = ("light_box", "camera_box", "target_box")


def boxes_sidecar(path: str) -> str:
    """Where an XML scene's boxes live: ``FILE.boxes.json`` beside ``FILE.xml``."""
    root, _ = os.path.splitext(str(path))
    return root + ".boxes.json"


def read_boxes_sidecar(path: str) -> dict | None:
    """The boxes of XML scene ``path`` from its sidecar (:func:`boxes_sidecar`): ``{"light_box",
    "camera_box", "target_box": [[x0,y0,z0],[x1,y1,z1]], "fov_range": [lo, hi] deg or None}``, world
    units (``light_box`` absent or null: None, the scene's lights are fixed); None when there is no sidecar. SceneError (one line) for a sidecar that is not JSON, lacks
    a box or holds a malformed box or fov range."""
    side = boxes_sidecar(path)
    if not os.path.isfile(side):
        return None
    try:
        boxes = json.loads(open(side, encoding="utf-8").read())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{side} is not JSON: {exc}") from None
    if not isinstance(boxes, dict):
        raise SceneError(f"{side} must hold an object with {', '.join(BOX_KEYS)}")
    missing = [k for k in BOX_KEYS if k not in boxes and k != "light_box"]
    if missing:
        raise SceneError(f"{side} lacks {', '.join(missing)}")
    out = {k: None if k == "light_box" and boxes.get(k) is None else validate_box(f"{side}: {k}", boxes[k]).tolist()
           for k in BOX_KEYS}
    own = boxes.get("light_boxes")
    if own is not None and not isinstance(own, dict):
        raise SceneError(f"{side}: light_boxes must map point light ids to [[x0,y0,z0],[x1,y1,z1]]")
    if own:
        out["light_boxes"] = {n: validate_box(f"{side}: light_boxes.{n}", b).tolist() for n, b in own.items()}
    out["fov_range"] = boxes.get("fov_range")
    if out["fov_range"] is not None:
        try:
            out["fov_range"] = list(check_fov_range(out["fov_range"], f"{side}: fov_range"))
        except ValueError as exc:
            raise SceneError(str(exc)) from None
    return out


def xml_boxes(path: str, light_box, camera_box, target_box, light_boxes=None) -> tuple:
    """The three boxes of an XML scene and its point lights' own boxes: those given, the others from
    its sidecar (the camera and target boxes needed; no light box: the scene's lights are fixed; no
    light boxes: None)."""
    given = dict(zip(BOX_KEYS, (light_box, camera_box, target_box)))
    side = {}
    if any(b is None for b in given.values()) or light_boxes is None:
        side = read_boxes_sidecar(path)
        missing = next((k for k, b in given.items() if b is None and k != "light_box"), None)
        if side is None and missing is not None:
            raise SceneError(f"scene=xml needs scene.{missing}=[[x0,y0,z0],[x1,y1,z1]] "
                             f"(or the boxes in {boxes_sidecar(path)})")
        side = side or {}
    given = {k: side.get(k) if b is None else b for k, b in given.items()}
    return (*(given[k] for k in BOX_KEYS), (side.get("light_boxes") if light_boxes is None else light_boxes) or None)
