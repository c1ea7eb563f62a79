"""Sphinx extension: give the paper's own equations the paper's numbers.

A displayed equation labelled ``paper-eq-<numbers>`` shows, and is referenced by, the
numbers of the paper instead of Sphinx's chapter-based ones: ``paper-eq-37`` is (37),
``paper-eq-3to6`` is (3-6) and ``paper-eq-7-21`` is (7, 21).  Every other equation keeps
its Sphinx number (chapter.equation), so the two never look alike.
"""
from __future__ import annotations

import re

PREFIX = "equation-paper-eq-"
_PART = re.compile(r"^\d+(to\d+)?$")


def paper_number(node_id: str) -> str | None:
    """The displayed number for a node id, e.g. ``'3–6'``, or None if it is not a paper label."""
    if not node_id.startswith(PREFIX):
        return None
    parts = node_id[len(PREFIX):].split("-")
    if not parts or not all(_PART.match(p) for p in parts):
        return None
    return ", ".join(p.replace("to", "\u2013") for p in parts)


def _renumber(app, env):
    for numbers in env.toc_fignumbers.values():
        math = numbers.get("displaymath", {})
        for node_id in list(math):
            label = paper_number(node_id)
            if label is not None:
                math[node_id] = (label,)
    return []


def setup(app):
    # after sphinx's TocTreeCollector has assigned the figure and equation numbers
    app.connect("env-get-updated", _renumber, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
