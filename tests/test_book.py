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
    "10-heave",
    "11-mekf-design",
    "12-manoeuvres",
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
def test_no_cell_of_a_chapter_shows_a_warning(book_html: Path, name: str):
    """A warning raised by a cell's own code is shown with the kernel's temporary file
    (``/tmp/ipykernel_<pid>/...``): a message to the reader about our code, and a path that
    differs from build to build."""
    import re

    text = (book_html / "notebooks" / f"{name}.html").read_text(encoding="utf-8")
    found = re.findall(r"ipykernel_\d+/\d+\.py:\d+: \w+", text)
    assert not found, f"{name} shows a warning from its own cells: {found}"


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
                                         "notebooks/09-real-motion", "notebooks/10-heave", "notebooks/11-mekf-design",
                                         "notebooks/12-manoeuvres"]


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


# --------------------------------------------------------------------------- the claims table
class _TableParser(HTMLParser):
    """The text of every cell of every ``<table>`` row: ``rows`` is a list of lists of str."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.rows: list[list[str]] = []
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th") and self.rows:
            self._cell = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append(" ".join("".join(self._cell).split()))
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def claims_rule_problems(measured: str) -> list[str]:
    """What a "We measure" cell of the claims table lacks: a statistical row (one that speaks
    of seeds or runs) must give n, and one that reports a mean or a share must give its 95 %
    interval."""
    problems = []
    statistical = re.search(r"\b(seeds|runs)\b", measured)       # one named seed is one run
    if statistical and "n =" not in measured:
        problems.append("no n")
    if statistical and re.search(r"\bmean\b|% of", measured) and "interval" not in measured:
        problems.append("no interval")
    return problems


def test_the_claims_rule_fails_on_a_row_without_interval_or_n():
    assert claims_rule_problems("mean RMSE 0.08 deg over 20 seeds") == ["no n", "no interval"]
    assert claims_rule_problems("mean RMSE 0.08 deg (95 % interval 0.07 to 0.09), n = 20 seeds") == []
    assert claims_rule_problems("Hs = 5.28 m") == []
    assert claims_rule_problems("maxima of one record (seed 11): 8.4 deg") == []


def test_every_statistical_row_of_the_claims_table_has_an_interval_and_n(book_html: Path):
    parser = _TableParser()
    parser.feed((book_html / "book" / "claims.html").read_text(encoding="utf-8"))
    rows = [r for r in parser.rows if len(r) == 4 and r[0] != "The paper says"]
    assert len(rows) >= 15, len(rows)
    bad = {r[0][:60]: claims_rule_problems(r[1]) for r in rows if claims_rule_problems(r[1])}
    assert not bad, bad


class _ProseParser(HTMLParser):
    """The text a reader reads on a page: everything inside ``<main>`` but code (``pre``,
    ``code``, ``script``, ``style``), so prose, captions and output tables."""

    SKIP = {"pre", "code", "script", "style", "math"}

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.text: list[str] = []
        self._in_main = 0
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        if tag == "main":
            self._in_main += 1
        elif tag in self.SKIP:
            self._skip += 1

    def handle_endtag(self, tag):
        if tag == "main":
            self._in_main -= 1
        elif tag in self.SKIP and self._skip:
            self._skip -= 1

    def handle_data(self, data):
        if self._in_main and not self._skip:
            self.text.append(data)


NON_NUMBERS = re.compile(r"\b(?:nan|NaN|inf)\b|\bNone\b(?! of)|np\.float64\(|np\.int64\(")


def non_numbers(text: str) -> list[str]:
    """Places in ``text`` where a missing or non-finite value, or a NumPy scalar repr, was printed."""
    return [text[max(0, m.start() - 40):m.end() + 20] for m in NON_NUMBERS.finditer(text)]


def test_the_non_number_check_can_fail():
    assert non_numbers("the RMSE is nan deg")
    assert non_numbers("gain np.float64(1.0)")
    assert non_numbers("the value is None here")
    assert not non_numbers("a nano-second, infinite, Nonetheless; None of them")


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_no_chapter_prints_nan_none_inf_or_a_numpy_scalar(book_html: Path, name: str):
    parser = _ProseParser()
    parser.feed((book_html / "notebooks" / f"{name}.html").read_text(encoding="utf-8"))
    found = non_numbers(" ".join("".join(parser.text).split()))
    assert not found, f"{name}: {found[:5]}"


@pytest.mark.parametrize("page", ["intro", "claims", "errata"])    # the pages that carry glue
def test_no_book_page_prints_nan_none_inf_or_a_numpy_scalar(book_html: Path, page: str):
    parser = _ProseParser()
    parser.feed((book_html / "book" / f"{page}.html").read_text(encoding="utf-8"))
    found = non_numbers(" ".join("".join(parser.text).split()))
    assert not found, f"{page}: {found[:5]}"
