"""End-to-end test: build the whole Jupyter Book once, then inspect _build/html.

The build runs ``scripts/build_book.sh`` (every notebook executed, ``-W -n``; the fixture
``book_build`` in conftest.py, one build per session shared by every ``book`` test), so any
notebook error or Sphinx warning fails ``test_build_succeeds``.  The log goes to
``_build/book-build.log``; execution tracebacks to ``_build/html/reports/``.
"""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

pytestmark = pytest.mark.book

NOTEBOOKS = [
    "01-wave-spectrum",
    "02-ship-motion",
    "03-imu-sensor-model",
    "04-jacobians",
    "05-ekf",
    "06-comparison",
    "07-sea-states",
    "08-real-data",
    "09-real-motion",
]

# Page -> the paper's figure its captions must name.
PAPER_FIGURES = {
    "01-wave-spectrum": "Figure 2",
    "02-ship-motion": "Figure 3",
    "03-imu-sensor-model": "Figure 4",
}

ERROR_MARKERS = [
    'class="output error"',
    "output traceback",
    "Traceback (most recent call last)",
    "ansi-red",
]


class _PageParser(HTMLParser):
    """Collect <img src>, script/link URLs and <figcaption> texts of one page."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.img_srcs: list[str] = []
        self.urls: list[str] = []
        self.captions: list[str] = []
        self._caption_depth = 0
        self._caption_text: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img" and attrs.get("src"):
            self.img_srcs.append(attrs["src"])
        for key in ("src", "href"):
            if attrs.get(key):
                self.urls.append(attrs[key])
        if tag == "figcaption":
            self._caption_depth += 1
            if self._caption_depth == 1:
                self._caption_text = []

    def handle_endtag(self, tag):
        if tag == "figcaption" and self._caption_depth:
            self._caption_depth -= 1
            if self._caption_depth == 0:
                self.captions.append(" ".join("".join(self._caption_text).split()))

    def handle_data(self, data):
        if self._caption_depth:
            self._caption_text.append(data)


def _parse(page: Path) -> _PageParser:
    parser = _PageParser()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser


# The build itself is the session fixture ``book_build`` (tests/conftest.py), shared with
# the other ``book`` tests; ``book_html`` is its HTML folder.


def test_build_succeeds(book_html: Path):
    assert book_html.is_dir()


def test_index_exists(book_html: Path):
    assert (book_html / "index.html").is_file()


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_page_has_no_error_output(book_html: Path, name: str):
    page = book_html / "notebooks" / f"{name}.html"
    assert page.is_file(), f"{page} was not built"
    text = page.read_text(encoding="utf-8")
    found = [m for m in ERROR_MARKERS if m in text]
    assert not found, f"{page.name} shows error output: {found}"


def test_mathjax_is_not_loaded_from_a_cdn(book_html: Path, book_build):
    cdn = re.compile(r"cdn\.jsdelivr|cdnjs", re.IGNORECASE)
    offenders = []
    for page in book_build.pages():
        for url in _parse(page).urls:
            if cdn.search(url) and "mathjax" in url.lower():
                offenders.append(f"{page.relative_to(book_html)}: {url}")
    assert not offenders, "MathJax loaded from a CDN:\n" + "\n".join(offenders)


def test_mathjax_is_bundled(book_html: Path, book_build):
    assert (book_html / "_static" / "mathjax" / "tex-chtml.js").is_file()
    # Sphinx adds the MathJax <script> only to pages that contain math.
    math_pages = [p for p in book_build.pages() if 'class="math' in p.read_text(encoding="utf-8")]
    assert math_pages, "no page of the book contains math"
    for page in math_pages:
        urls = _parse(page).urls
        assert any(u.endswith("_static/mathjax/tex-chtml.js") for u in urls), (
            f"{page.relative_to(book_html)} has math but does not load the bundled MathJax"
        )


def test_relative_images_exist(book_html: Path, book_build):
    missing = []
    for page in book_build.pages():
        for src in _parse(page).img_srcs:
            parts = urlsplit(src)
            if parts.scheme or parts.netloc or src.startswith("data:"):
                continue
            target = (page.parent / unquote(parts.path)).resolve()
            if not target.is_file():
                missing.append(f"{page.relative_to(book_html)}: {src}")
    assert not missing, "broken <img> references:\n" + "\n".join(missing)


@pytest.mark.parametrize("name,figure", sorted(PAPER_FIGURES.items()))
def test_figure_captions_name_the_paper_figure(book_html: Path, name: str, figure: str):
    page = book_html / "notebooks" / f"{name}.html"
    captions = _parse(page).captions
    assert any(figure in c for c in captions), (
        f"no figure caption on {name} mentions {figure!r}; captions: {captions}"
    )


@pytest.mark.parametrize("name, number", [
    ("01-wave-spectrum", "37"), ("02-ship-motion", "38"), ("04-jacobians", "3\u20136"),
    ("04-jacobians", "9"), ("04-jacobians", "10\u201320"),
])
def test_paper_equations_carry_the_papers_numbers(book_html: Path, name: str, number: str):
    page = (book_html / "notebooks" / f"{name}.html").read_text(encoding="utf-8")
    assert re.search(r'class="eqno">\(' + re.escape(number) + r'\)', page), f"({number}) not on {name}"


def test_the_introduction_links_the_which_filter_box(book_html: Path):
    intro = (book_html / "book" / "intro.html").read_text(encoding="utf-8")
    assert "09-real-motion.html#sec-which-filter" in intro
    page = (book_html / "notebooks" / "09-real-motion.html").read_text(encoding="utf-8")
    assert 'id="sec-which-filter"' in page and "Which filter to use" in page


def test_the_introduction_names_every_chapter_and_beyond_the_paper_is_its_own_part(book_html: Path):
    intro = (book_html / "book" / "intro.html").read_text(encoding="utf-8")
    for name in NOTEBOOKS:
        assert f"../notebooks/{name}.html#" in intro, f"the introduction does not link {name}"
    import yaml
    toc = yaml.safe_load((Path(__file__).resolve().parents[1] / "_toc.yml").read_text())
    parts = {p["caption"]: [c["file"] for c in p["chapters"]] for p in toc["parts"]}
    assert parts["Beyond the paper"] == ["notebooks/07-sea-states", "notebooks/08-real-data",
                                         "notebooks/09-real-motion"]


def test_figures_have_twice_the_pixels_they_are_shown_at(book_html: Path):
    from PIL import Image

    seen = 0
    for name in NOTEBOOKS:
        page = (book_html / "notebooks" / f"{name}.html").read_text(encoding="utf-8")
        for tag in re.findall(r'<img [^>]*src="\.\./_images/[^"]+\.png"[^>]*>', page):
            src = re.search(r'src="\.\./(_images/[^"]+)"', tag).group(1)
            width = re.search(r'width:\s*(\d+)px', tag)
            assert width, f"{name}: {src} has no display width"
            assert "height" not in tag, f"{name}: {src} has a fixed height (squashed when the page is narrow)"
            pixels = Image.open(book_html / src).size[0]
            assert pixels >= 1.9 * int(width.group(1)), (name, src, pixels, width.group(1))
            seen += 1
    assert seen >= 20


def test_no_page_says_between_a_number_and_itself_or_counts_zero_as_only(book_html: Path):
    for page in sorted(book_html.rglob("*.html")):
        text = " ".join(re.sub(r"<[^>]+>", " ", page.read_text(encoding="utf-8")).split())
        same = re.search(r"between (-?\d[\d.]*) and \1(?![\d.])", text)
        assert not same, f"{page.name}: {same.group(0)!r}"
        assert not re.search(r"\bonly 0 \w", text), f"{page.name}: 'only 0 ...'"
