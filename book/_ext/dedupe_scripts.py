"""Sphinx extension: drop duplicate <script> entries from each page.

Sphinx 7.4 lists an inline script (``app.add_js_file(None, body=...)``) twice when an
extension adds it after the builder is initialised: once as registered (filename ``None``)
and again, in ``prepare_writing``, from the registry (filename ``''``), and the two are not
equal.  sphinx-thebe adds ``const THEBE_JS_URL = ...`` that way, so every page threw
"Identifier 'THEBE_JS_URL' has already been declared" in the browser console
(tests/test_browser.py).  This keeps the first of identical entries.
"""
from __future__ import annotations


def _key(js):
    filename = getattr(js, "filename", js) or ""
    attributes = getattr(js, "attributes", {})
    return (str(filename), getattr(js, "priority", 500), tuple(sorted(attributes.items())))


def _dedupe(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, unique = set(), []
    for js in scripts:
        key = _key(js)
        if key not in seen:
            seen.add(key)
            unique.append(js)
    context["script_files"] = unique


def setup(app):
    app.connect("html-page-context", _dedupe)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
