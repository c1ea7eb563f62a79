"""The built book as a reader sees it: offline, in a real headless Chromium.

``test_no_page_loads_remote_resources`` reads the HTML and CSS files (no browser).  The
other tests open every page of ``_build/html`` from ``file://`` in Debian's Chromium
(``/usr/bin/chromium``, or ``$SHIPEKF_CHROMIUM``) driven by Playwright, with every request
that is not ``file:``/``data:``/``blob:`` aborted and recorded, and check that the
equations are typeset, every image loaded, nothing was logged as an error and every
internal link and anchor resolves, and that at the 1280 x 900 viewport no displayed
equation or table is wider than its text column.  Screenshots go to
``_build/screenshots/``.

Without Chromium or the ``playwright`` package these tests are skipped, unless
``SHIPEKF_REQUIRE_BROWSER=1`` (set by ``.ci/run``): then they fail.
"""
from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

pytestmark = pytest.mark.book

CHROMIUM = os.environ.get("SHIPEKF_CHROMIUM", "/usr/bin/chromium")
# Flags of the machine's doc (.library env): no background traffic, no GPU, root-safe.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")
# Raw TeX that MathJax would have replaced had it run.
RAW_TEX = re.compile(r"\$\$|\\\(|\\\)|\\\[|\\\]|\\begin\{")
# Page -> screenshot name.
SCREENSHOTS = {"book/intro.html": "intro", "notebooks/01-wave-spectrum.html": "01-wave-spectrum"}


# --------------------------------------------------------------------------- static check
class _ResourceParser(HTMLParser):
    """URLs a page *loads* (not <a> links): script/img/iframe/source src, <link> href, inline
    ``url(...)`` in style attributes."""

    LOADERS = {"script", "img", "iframe", "source", "video", "audio", "embed", "track", "input"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.loads: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag in self.LOADERS and attrs.get("src"):
            self.loads.append(f"<{tag} src={attrs['src']}>")
        if tag == "object" and attrs.get("data"):
            self.loads.append(f"<object data={attrs['data']}>")
        if tag == "link" and attrs.get("href"):
            self.loads.append(f"<link rel={attrs.get('rel')} href={attrs['href']}>")
        for url in re.findall(r"url\(\s*['\"]?([^'\")]+)", attrs.get("style") or ""):
            self.loads.append(f"<{tag} style=url({url})>")


REMOTE = re.compile(r"(?:src|href|data|url)[=(]\s*['\"]?(?:https?:)?//", re.IGNORECASE)


def test_no_page_loads_remote_resources(book_build):
    """No page or stylesheet of the book fetches a script, font, style sheet or image from
    the network (external <a> links, e.g. DOIs, are fine)."""
    offenders = []
    for page in book_build.pages():
        for load in _parse_loads(page):
            if REMOTE.search(load):
                offenders.append(f"{page.relative_to(book_build.html)}: {load}")
    css_remote = re.compile(r"(?:url\(\s*['\"]?|@import\s+['\"])(?:https?:)?//", re.IGNORECASE)
    for css in sorted(book_build.html.rglob("*.css")):
        for match in css_remote.finditer(css.read_text(encoding="utf-8", errors="replace")):
            offenders.append(f"{css.relative_to(book_build.html)}: {match.group(0)}...")
    assert not offenders, "the book loads resources from the network:\n" + "\n".join(offenders)


def _parse_loads(page: Path) -> list[str]:
    parser = _ResourceParser()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser.loads


def test_status_page_lists_every_notebook_and_the_versions(book_build):
    """book/status: the execution table has a row per executed notebook, each a success,
    and the versions table names every package with a version."""
    text = book_build.html.joinpath("book", "status.html").read_text(encoding="utf-8")
    tables = re.findall(r"<table.*?</table>", text, re.S)
    assert len(tables) == 2, f"expected the execution and the versions table, found {len(tables)}"
    cells = lambda table: [" ".join(re.sub(r"<[^>]+>", " ", c).split())  # noqa: E731
                           for c in re.findall(r"<td.*?</td>", table, re.S)]
    executed = sorted(p.relative_to(book_build.jupyter_execute).with_suffix("").as_posix()
                      for p in book_build.jupyter_execute.rglob("*.ipynb"))
    rows = cells(tables[0])
    for docname in executed:
        assert docname in rows, f"{docname} missing from the execution table"
    assert rows.count("ok") == len(executed), "not every notebook is marked as a success"
    assert "\u2705" not in text and "\u274c" not in text, "emoji marks (empty boxes without an emoji font)"
    versions = {r[0]: r[1:] for r in zip(*[iter(cells(tables[1]))] * 4)}   # installed, pinned, as pinned
    for name in ("python", "numpy", "scipy", "matplotlib", "pandas", "filterpy", "jupyter-book",
                 "myst-nb", "sphinx", "shipekf"):
        assert re.fullmatch(r"\d+(\.\w+)+", versions.get(name, ("",))[0]), f"{name}: {versions.get(name)!r}"
    asked = (Path(__file__).resolve().parents[1] / "environment.txt").read_text().splitlines()[0]
    for name in ("numpy", "filterpy", "sympy", "vqf", "ahrs", "numba", "import-linter"):
        assert name in asked and versions[name][2] == "yes", (name, versions.get(name))


# --------------------------------------------------------------------------- the browser
def _browser_or_skip():
    """Import Playwright's sync API, or skip (fail under SHIPEKF_REQUIRE_BROWSER=1)."""
    required = os.environ.get("SHIPEKF_REQUIRE_BROWSER") == "1"
    problem = None
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        problem = (f"Chromium not found at {CHROMIUM} (Debian: apt-get install chromium; "
                   f"or set SHIPEKF_CHROMIUM)")
    else:
        try:
            from playwright.sync_api import sync_playwright
        except ImportError as exc:
            problem = f"the Python package 'playwright' is not installed ({exc})"
    if problem:
        if required:
            pytest.fail(f"SHIPEKF_REQUIRE_BROWSER=1 but {problem}")
        pytest.skip(problem)
    return sync_playwright


@dataclass
class PageReport:
    """What one page did in the browser."""

    url: str
    remote_requests: list[str] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    has_math: bool = False
    mathjax_loaded: bool = False
    mjx_containers: int = 0
    mjx_errors: list[str] = field(default_factory=list)
    raw_tex: list[str] = field(default_factory=list)
    images: int = 0
    broken_images: list[str] = field(default_factory=list)
    links: list[str] = field(default_factory=list)
    ids: set[str] = field(default_factory=set)
    measured: dict[str, int] = field(default_factory=dict)   # {"equations": n, "tables": n}
    too_wide: list[str] = field(default_factory=list)
    load_error: str | None = None


# Runs in the page once it has loaded; waits for MathJax and every image.
_INSPECT = r"""
async () => {
  const out = {};
  out.hasMath = document.querySelector('.math, .MathJax, span.math, div.math') !== null;
  out.mathjaxLoaded = false;
  if (document.querySelector('script[src*="mathjax"]')) {
    const t0 = Date.now();
    while (!(window.MathJax && MathJax.startup && MathJax.startup.promise) && Date.now() - t0 < 10000) {
      await new Promise(r => setTimeout(r, 50));
    }
    if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
      await MathJax.startup.promise;
      out.mathjaxLoaded = true;
    }
  }
  out.mjx = document.querySelectorAll('mjx-container').length;
  out.mjxErrors = [...document.querySelectorAll('mjx-merror')].map(e => e.getAttribute('data-mjx-error') || e.textContent).slice(0, 10);

  const skip = 'pre, code, script, style, textarea, mjx-container, .highlight';
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const raw = [];
  const pat = /RAW_TEX/;
  while (walker.nextNode()) {
    const node = walker.currentNode, el = node.parentElement;
    if (!el || el.closest(skip) || !el.checkVisibility()) continue;
    if (pat.test(node.data)) raw.push(node.data.trim().slice(0, 160));
  }
  out.rawTex = raw.slice(0, 20);

  const imgs = [...document.images];
  await Promise.all(imgs.map(img => {
    img.loading = 'eager';
    if (img.complete) return null;
    return new Promise(r => { img.addEventListener('load', r); img.addEventListener('error', r);
                              setTimeout(r, 15000); });
  }));
  out.images = imgs.length;
  out.brokenImages = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));

  out.links = [...document.querySelectorAll('a[href], link[href][rel~="next"], link[href][rel~="prev"], ' +
                                            'link[href][rel~="index"], link[href][rel~="search"]')]
      .map(a => a.href);
  out.ids = [...document.querySelectorAll('[id]')].map(e => e.id)
      .concat([...document.querySelectorAll('a[name]')].map(e => e.getAttribute('name')));

  // Widths in the text column.  The column is the content box of the article; an element
  // fits when its own box (not that of the theme's scrolling wrapper, div.math or the cell
  // output, which would hide the overflow) lies inside it.  A displayed equation must fit
  // beside its number: in its mjx-container, which the floated (N) narrows.  Collapsed
  // cells (<details>) are opened for the measure and closed again.
  out.measured = {equations: 0, tables: 0};
  out.tooWide = [];
  const col = document.querySelector('main .bd-article');
  if (col) {
    const closed = [...col.querySelectorAll('details:not([open])')];
    closed.forEach(d => { d.open = true; });
    const cs = getComputedStyle(col), cr = col.getBoundingClientRect();
    const left = cr.left + parseFloat(cs.paddingLeft), right = cr.right - parseFloat(cs.paddingRight);
    const px = x => Math.round(x);
    const tex = c => {
      try {
        const item = MathJax.startup.document.getMathItemsWithin(c)[0];
        if (item) return item.math.trim().replace(/\s+/g, ' ');
      } catch (e) { /* fall through */ }
      return c.textContent.trim();
    };
    for (const c of col.querySelectorAll('mjx-container[display="true"]')) {
      const m = c.querySelector('mjx-math');
      if (!m || !c.checkVisibility()) continue;
      out.measured.equations += 1;
      const mr = m.getBoundingClientRect(), box = c.getBoundingClientRect();
      const room = Math.min(c.clientWidth, right - box.left);
      if (mr.width > room + 1 || mr.right > right + 1 || mr.left < left - 1) {
        const holder = c.closest('[id]');
        const eqno = c.parentElement && c.parentElement.querySelector('.eqno');
        const label = [eqno ? eqno.textContent.replace('#', '').trim() : '',
                       holder && holder !== col ? '#' + holder.id : ''].filter(Boolean).join(' ');
        out.tooWide.push(`equation ${label || '(unnumbered)'} '${tex(c).slice(0, 60)}': ` +
                         `${px(mr.width)} px wide, ${px(room)} px of room (column ${px(right - left)} px)`);
      }
    }
    for (const t of col.querySelectorAll('table')) {
      if (!t.checkVisibility()) continue;
      out.measured.tables += 1;
      const tr = t.getBoundingClientRect();
      if (tr.width > right - left + 1 || tr.right > right + 1 || tr.left < left - 1) {
        const head = [...t.querySelectorAll('tr')].slice(0, 2)
            .map(row => [...row.children].map(x => x.textContent.trim()).filter(Boolean).join(' | '))
            .filter(Boolean).join(' / ');
        out.tooWide.push(`table '${head.slice(0, 80)}': ${px(tr.width)} px wide, ` +
                         `column ${px(right - left)} px (from ${px(tr.left - left)} px)`);
      }
    }
    closed.forEach(d => { d.open = false; });
  }
  return out;
}
""".replace("RAW_TEX", RAW_TEX.pattern.replace("/", r"\/"))


class BookBrowser:
    """One Chromium (fresh profile), every non-local request aborted and recorded."""

    def __init__(self, sync_playwright, profile: Path):
        self._pw_cm = sync_playwright()
        self._pw = self._pw_cm.__enter__()
        self.context = self._pw.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 900})
        self.context.route("**/*", self._route)
        self._current: PageReport | None = None

    def _route(self, route):
        url = route.request.url
        if url.startswith(LOCAL_SCHEMES):
            route.continue_()
            return
        if self._current is not None and url not in self._current.remote_requests:
            self._current.remote_requests.append(url)
        route.abort()

    def visit(self, url: str, screenshot: Path | None = None) -> PageReport:
        report = PageReport(url=url)
        self._current = report
        page = self.context.new_page()

        def on_request(request):
            if not request.url.startswith(LOCAL_SCHEMES) and request.url not in report.remote_requests:
                report.remote_requests.append(request.url)

        page.on("request", on_request)
        page.on("requestfailed", lambda r: report.failed_requests.append(f"{r.url}: {r.failure}"))
        page.on("console", lambda m: report.console_errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: report.console_errors.append(f"uncaught: {e}"))
        try:
            page.goto(url, wait_until="load", timeout=60_000)
            data = page.evaluate(_INSPECT)
            report.has_math = data["hasMath"]
            report.mathjax_loaded = data["mathjaxLoaded"]
            report.mjx_containers = data["mjx"]
            report.mjx_errors = data["mjxErrors"]
            report.raw_tex = data["rawTex"]
            report.images = data["images"]
            report.broken_images = data["brokenImages"]
            report.links = data["links"]
            report.ids = set(data["ids"])
            report.measured = data["measured"]
            report.too_wide = data["tooWide"]
            if screenshot is not None:
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(screenshot))
                page.screenshot(path=str(screenshot.with_name(screenshot.stem + "-full.png")), full_page=True)
                fig = page.locator("figure img").first
                if fig.count():
                    fig.scroll_into_view_if_needed()
                    page.locator("figure").first.screenshot(
                        path=str(screenshot.with_name(screenshot.stem + "-figure.png")))
        except Exception as exc:  # noqa: BLE001 - reported per page by the tests
            report.load_error = f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
        finally:
            page.close()
            self._current = None
        return report

    def close(self):
        self.context.close()
        self._pw_cm.__exit__(None, None, None)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    sync_playwright = _browser_or_skip()
    b = BookBrowser(sync_playwright, tmp_path_factory.mktemp("chromium-profile"))
    yield b
    b.close()


@pytest.fixture(scope="module")
def reports(browser, book_build) -> dict[str, PageReport]:
    """Every page of the book, visited once: ``{path relative to html/: PageReport}``."""
    shots = book_build.screenshots
    shutil.rmtree(shots, ignore_errors=True)
    out = {}
    for page in book_build.pages():
        rel = page.relative_to(book_build.html).as_posix()
        if rel == "index.html":
            continue  # a meta-refresh redirect to the root page: test_index_redirects
        shot = shots / f"{SCREENSHOTS[rel]}.png" if rel in SCREENSHOTS else None
        out[rel] = browser.visit(page.as_uri(), screenshot=shot)
    return out


def _fmt(problems: dict[str, list]) -> str:
    return "\n".join(f"  {page}: {item}" for page, items in problems.items() for item in items)


# --------------------------------------------------------------------------- tests
def test_the_network_block_is_effective(browser, tmp_path):
    """The harness itself: a page that asks for a remote image is seen and stopped."""
    page = tmp_path / "probe.html"
    page.write_text('<!doctype html><img src="http://127.0.0.1:9/probe.png"><p>probe</p>')
    report = browser.visit(page.as_uri())
    assert report.load_error is None, report.load_error
    assert report.remote_requests == ["http://127.0.0.1:9/probe.png"]
    assert report.broken_images == ["http://127.0.0.1:9/probe.png"]


def test_every_page_was_opened(reports, book_build):
    assert len(reports) >= 10, sorted(reports)
    errors = {p: [r.load_error] for p, r in reports.items() if r.load_error}
    assert not errors, "pages that could not be opened:\n" + _fmt(errors)


def test_index_redirects_to_the_root_page(browser, book_build):
    page = browser.context.new_page()
    try:
        page.goto((book_build.html / "index.html").as_uri(), wait_until="load")
        page.wait_for_url("**/book/intro.html", timeout=10_000)
    finally:
        page.close()


def test_no_request_leaves_the_machine(reports):
    remote = {p: r.remote_requests for p, r in reports.items() if r.remote_requests}
    assert not remote, "pages tried to fetch from the network (blocked):\n" + _fmt(remote)


def test_every_local_resource_loads(reports):
    failed = {p: r.failed_requests for p, r in reports.items() if r.failed_requests}
    assert not failed, "requests that failed:\n" + _fmt(failed)


def test_no_console_errors(reports):
    errors = {p: r.console_errors for p, r in reports.items() if r.console_errors}
    assert not errors, "console errors:\n" + _fmt(errors)


def test_equations_are_typeset(reports):
    problems = {}
    for p, r in reports.items():
        items = []
        if r.has_math and not r.mathjax_loaded:
            items.append("has math but MathJax did not start")
        if r.has_math and r.mjx_containers == 0:
            items.append("has math but no <mjx-container>")
        items += [f"MathJax error: {e}" for e in r.mjx_errors]
        items += [f"raw TeX in the text: {t!r}" for t in r.raw_tex]
        if items:
            problems[p] = items
    assert not problems, "equations not typeset:\n" + _fmt(problems)
    math_pages = [p for p, r in reports.items() if r.mjx_containers]
    assert "book/conventions.html" in math_pages and any(p.startswith("notebooks/") for p in math_pages)


def test_equations_and_tables_fit_the_text_column(reports):
    """At 1280 x 900 px no displayed equation is wider than the room beside its number and
    no table is wider than the article's text column (1 px of slack): the theme puts both
    in horizontally scrolling boxes, so a wide one is clipped, not visibly broken."""
    wide = {p: r.too_wide for p, r in reports.items() if r.too_wide}
    assert not wide, "equations or tables wider than the text column at 1280 px:\n" + _fmt(wide)
    measured = {kind: sum(r.measured.get(kind, 0) for r in reports.values()) for kind in ("equations", "tables")}
    assert measured["equations"] >= 20 and measured["tables"] >= 10, measured


def test_every_image_loads(reports):
    broken = {p: r.broken_images for p, r in reports.items() if r.broken_images}
    assert not broken, "images that did not load (naturalWidth 0):\n" + _fmt(broken)
    assert sum(r.images for p, r in reports.items() if p.startswith("notebooks/")) >= 6


def _static_ids(path: Path) -> set[str]:
    text = path.read_text(encoding="utf-8", errors="replace")
    return set(re.findall(r"""\sid=["']([^"']+)["']""", text)) | set(re.findall(r"""<a\s[^>]*name=["']([^"']+)["']""", text))


def test_every_internal_link_resolves(reports, book_build):
    """Every href to a local file points to a file that exists, and every #anchor to an
    element of the target page (ids after the page's scripts ran, for visited pages)."""
    ids_by_path = {(book_build.html / p).resolve(): r.ids for p, r in reports.items()}
    root_uri = book_build.html.as_uri() + "/"
    broken = {}
    checked = 0
    for p, r in reports.items():
        for href in r.links:
            parts = urlsplit(href)
            if parts.scheme != "file":
                continue  # external links (https DOIs, mailto) are fine offline
            checked += 1
            shown = href.replace(root_uri, "")
            target = Path(unquote(parts.path))
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file():
                broken.setdefault(p, []).append(f"{shown}: no such file")
                continue
            frag = unquote(parts.fragment)
            if frag and target.suffix == ".html":
                ids = ids_by_path.get(target.resolve())
                if ids is None:
                    ids = _static_ids(target)
                if frag not in ids:
                    broken.setdefault(p, []).append(f"{shown}: no element with id {frag!r}")
    assert not broken, "broken internal links:\n" + _fmt(broken)
    assert checked > 50


def test_screenshots_saved(reports, book_build):
    for name in SCREENSHOTS.values():
        shot = book_build.screenshots / f"{name}.png"
        assert shot.is_file() and shot.stat().st_size > 10_000, shot
    assert (book_build.screenshots / "01-wave-spectrum-figure.png").is_file()
