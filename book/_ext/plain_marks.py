"""Sphinx extension: the execution table's status marks as words.

myst-nb's ``{nb-exec-table}`` marks each notebook with the emoji U+2705 or U+274C, which a
reader without an emoji font sees as an empty box.  This writes "ok" and "failed" instead.
"""
from __future__ import annotations

from docutils import nodes

MARKS = {"\u2705": "ok", "\u274c": "failed"}


def _words(app, doctree, docname):
    for text in list(doctree.findall(nodes.Text)):
        value = text.astext().strip()
        if value in MARKS:
            text.parent.replace(text, nodes.Text(MARKS[value]))


def setup(app):
    # after myst-nb has filled the table (it does so when the doctree is resolved)
    app.connect("doctree-resolved", _words, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
