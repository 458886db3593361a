"""Schema fields with their one-line descriptions, the one source of both the config defaults
(``experiments.config``) and ``--help`` (``experiments.command_help``): ``key(default, "help")`` for a
key, ``section(cls)`` for a section (described by its class docstring's first line), and the first
clause of a docstring entry for fields defined elsewhere (``reproject.checks.SearchFields``)."""
from __future__ import annotations

import copy
import re
from dataclasses import field


def key(default, help: str, *, required: bool = False):
    """A schema field: its default (a list or dict is copied per instance) and its one-line description.
    ``required``: the command refuses to run without it (the default is None and the help says so)."""
    meta = {"help": help, "required": required}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: copy.deepcopy(default), metadata=meta)
    return field(default=default, metadata=meta)


def section(cls):
    """A config section field: a fresh ``cls`` per instance, described by its docstring's first line."""
    return field(default_factory=cls, metadata={"help": (cls.__doc__ or "").strip().splitlines()[0]})


def first_clause(text: str) -> str:
    """The first clause of a description, parentheses and literal quotes dropped: a one-line help."""
    text = " ".join(text.replace("``", "").split())
    while re.search(r" ?\([^()]*\)", text):
        text = re.sub(r" ?\([^()]*\)", "", text)
    text = re.split(r"(?<=\w)[.;] ", text + " ", maxsplit=1)[0].strip().rstrip(".")
    return text.split(": ", 1)[0] if len(text) > 130 else text


def field_help(doc: str, name: str) -> str:
    """The first clause of field ``name``'s entry in a ``NAME: text`` docstring list (``a / b: text``
    covers several)."""
    entries = re.findall(r"^    (\w[\w /]*): (.*(?:\n {8}.*)*)", doc, re.M)
    return next((first_clause(t) for names, t in entries if name in [n.strip() for n in names.split("/")]), "")
