"""The files an XML scene reads and its fingerprint (the model cache's and the data cache's scene key)."""
from __future__ import annotations

import hashlib
import os

from rrf.scene.backend import mitsuba_module
from rrf.scene.validation import SceneError


def referenced_files(path: str) -> list[tuple[str, str]]:
    """Every file an XML scene reads besides itself, as (name, resolved path), in file order:
    included XML files and every ``filename`` property (meshes, textures, ...), resolved as Mitsuba
    resolves them (the scene file's folder first, then Mitsuba's file resolver)."""
    mi = mitsuba_module()
    root = os.path.dirname(os.path.abspath(path))
    if not hasattr(mi, "parser"):
        raise SceneError(f"scene.path {path}: finding the files an XML scene references needs mitsuba.parser, "
                         f"which Mitsuba {mi.__version__} lacks (3.9.1 has it)")
    state = mi.parser.parse_file(mi.parser.ParserConfig(mi.variant()), str(path))
    out = [(os.path.relpath(str(f), root), str(f)) for f in list(state.files)[1:]]
    resolver = mi.FileResolver(mi.file_resolver())
    resolver.prepend(root)
    for node in state.nodes:
        if "filename" in node.props:
            name = str(node.props["filename"])
            out.append((name, str(resolver.resolve(name))))
    seen, unique = set(), []
    for item in out:
        if item not in seen:
            seen.add(item)
            unique.append(item)
    return unique


def xml_fingerprint(path: str) -> str:
    """``xml:`` + a hash of the XML file and of every file it references (``referenced_files``):
    their names as written and their contents. An XML file that references no other file keeps the
    hash of its own bytes."""
    with open(path, "rb") as fh:
        h = hashlib.sha256(fh.read())
    files = referenced_files(path)
    if files:
        h = hashlib.sha256(h.digest())
        for name, resolved in files:
            h.update(b"\0" + name.encode() + b"\0")
            if os.path.isfile(resolved):
                with open(resolved, "rb") as fh:
                    h.update(hashlib.sha256(fh.read()).digest())
            else:
                h.update(b"<missing>")
    return "xml:" + h.hexdigest()[:16]
