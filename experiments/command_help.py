"""``--help`` of the commands: what a command does, its required keys, its job keys and the sections it
reads, from the command's module docstring and its typed schema (``experiments.config``: every key's
one-line description is its field's ``help``), with the defaults of the command's composed config
(``configs/<command>.yaml``, so a command's own YAML deltas show; ``experiments.common.help_page``).

``python -m experiments.COMMAND --help`` (or ``-h``) prints the command's page; ``--help SECTION``
(or ``--help=SECTION``; a dotted name for a nested section, e.g. ``bench.optim``) lists that
section's keys with their defaults and descriptions. Overrides on the same line are composed first,
so ``preset=debug --help data`` shows the debug sizes. Hydra's own help is never reached.
"""
from __future__ import annotations

import dataclasses
import enum
import importlib
import textwrap
import typing
from pathlib import Path

WIDTH = 100
DOC_LINES = 10  # at most this many lines of the module docstring's opening paragraphs


def help_request(argv: list[str]):
    """(topic or None, the other arguments) when ``argv`` asks for help, else None."""
    for i, a in enumerate(argv):
        if a in ("-h", "--help"):
            nxt = argv[i + 1] if i + 1 < len(argv) else ""
            topic = nxt if nxt and not nxt.startswith("-") and "=" not in nxt else None
            rest = argv[:i] + argv[i + 2 if topic else i + 1:]
            return topic, [r for r in rest if not r.startswith("-")]
        if a.startswith("--help="):
            return a.split("=", 1)[1] or None, [r for r in argv[:i] + argv[i + 1:] if not r.startswith("-")]
    return None


def show(value) -> str:
    """A value as it is written on the command line: ``null``, ``true``, ``[20,10]``, ``{slow:3.0}``."""
    from omegaconf import OmegaConf

    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=False)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, enum.Enum):
        return str(value.value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(show(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{k}:{show(v)}" for k, v in value.items()) + "}"
    return str(value)


def _choices(tp) -> str:
    """`` [a|b|c]`` for an enum type (also inside Optional or List), else ""."""
    for t in (tp, *typing.get_args(tp)):
        if isinstance(t, type) and issubclass(t, enum.Enum):
            return " [" + "|".join(str(m.value) for m in t) + "]"
    return ""


def is_section(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _fields(cls):
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


def key_line(name: str, f: dataclasses.Field, tp, value, indent: str = "  ") -> str:
    """``name = default  description``, wrapped at WIDTH."""
    required = bool(f.metadata.get("required"))
    shown = "(required)" if required and value is None else show(value)
    shown = shown if len(shown) <= 60 else shown[:56] + "...}"[:4 if shown.endswith("}") else 3]
    text = f"{name} = {shown}  {f.metadata.get('help', '')}{_choices(tp)}"
    return textwrap.fill(text, WIDTH, initial_indent=indent, subsequent_indent=indent + "    ", break_long_words=False,
                         break_on_hyphens=False)


def section_keys(cls, prefix: str = "") -> list[str]:
    """The dotted key names of a section, nested sections included."""
    out = []
    for f, tp in _fields(cls):
        out += section_keys(tp, f"{prefix}{f.name}.") if is_section(tp) else [prefix + f.name]
    return out


def _doc(command: str) -> list[str]:
    """The opening paragraphs of the command's module docstring, at most DOC_LINES lines."""
    doc = (importlib.import_module(f"experiments.{command}").__doc__ or "").strip()
    out = []
    for para in doc.split("\n\n"):
        lines = para.splitlines()
        if out and len(out) + 1 + len(lines) > DOC_LINES:
            break
        out += ([""] if out else []) + [ln.replace("``", "") for ln in lines]
    return out[:DOC_LINES]


def required_keys(schema) -> list[str]:
    return [f.name for f, _ in _fields(schema) if f.metadata.get("required")]


def command_help(command: str, cfg, config_dir: Path) -> str:
    """The page ``python -m experiments.COMMAND --help`` prints; ``cfg``: the command's composed config."""
    from experiments.config import SCHEMAS

    schema = SCHEMAS[command]
    fields = _fields(schema)
    required = required_keys(schema)
    lines = [f"usage: python -m experiments.{command} [KEY=VALUE ...] [--help [SECTION]]", "", *_doc(command), ""]
    lines.append("required: " + (", ".join(f"{k}=" for k in required) if required else "none (every key has a default)"))
    lines.append("keys (KEY=VALUE):")
    lines += [key_line(f.name, f, tp, cfg.get(f.name)) for f, tp in fields if not is_section(tp)]
    lines.append("sections (SECTION.KEY=VALUE; --help SECTION: its keys, defaults and descriptions):")
    for f, tp in fields:
        if is_section(tp):
            keys = ", ".join(g.name + (".*" if is_section(gt) else "") for g, gt in _fields(tp))
            lines.append(textwrap.fill(f"{f.name}: {keys}", WIDTH, initial_indent="  ", subsequent_indent="      "))
    groups = _groups(command, config_dir)
    if groups:
        lines.append("choices: " + "; ".join(groups))
    return "\n".join(lines)


def _groups(command: str, config_dir: Path) -> list[str]:
    """``scene=a|b|c`` and ``preset=...`` where the command's YAML selects those groups."""
    text = (config_dir / f"{command}.yaml").read_text()
    out = []
    for group in ("scene", "preset"):
        if f"  - {group}: " in text:
            options = sorted(p.stem for p in (config_dir / group).glob("*.yaml"))
            out.append(f"{group}={'|'.join(options)}")
    return out


def section_help(command: str, topic: str, cfg) -> str:
    """The page of ``--help SECTION`` (a dotted name for a nested section; a job key gives its own line).
    Raises KeyError naming the sections when ``topic`` is none of the command's."""
    from experiments.config import SCHEMAS

    cls, node, path = SCHEMAS[command], cfg, []
    for part in topic.split("."):
        match = [(f, tp) for f, tp in _fields(cls) if f.name == part] if is_section(cls) else []
        if not match:
            sections = [f.name for f, tp in _fields(SCHEMAS[command]) if is_section(tp)]
            raise KeyError(f"{command} has no section or key {topic!r}; its sections: {', '.join(sections)}")
        f, cls = match[0]
        node, path = node.get(part), path + [part]
    if not is_section(cls):
        return key_line(topic, f, cls, node, indent="")
    lines = [f"{topic}: {f.metadata.get('help', '')}"]
    lines += _section_lines(cls, node, "")
    return "\n".join(lines)


def _section_lines(cls, node, prefix: str) -> list[str]:
    out = []
    for f, tp in _fields(cls):
        if is_section(tp):
            out += _section_lines(tp, node.get(f.name), f"{prefix}{f.name}.")
        else:
            out.append(key_line(prefix + f.name, f, tp, node.get(f.name)))
    return out
