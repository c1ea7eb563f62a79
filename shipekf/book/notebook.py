"""Glue between the book's notebooks and :mod:`shipekf`: parameter resolution and ``glue``.

Every chapter starts with a papermill ``parameters`` cell (``scenario_file``, ``beaufort``,
``seed``, all ``None`` by default) followed by ``scenario, seed = setup(scenario_file,
beaufort, seed)``.
"""
from __future__ import annotations

import os

import numpy as np

from shipekf.sea.beaufort import check_beaufort
from shipekf.study.scenario import Scenario

ENV_SCENARIO = "SHIPEKF_SCENARIO"
ENV_BEAUFORT = "SHIPEKF_BEAUFORT"
ENV_SEED = "SHIPEKF_SEED"


def _seed(value) -> int:
    """A seed from a parameter or an environment variable: a non-negative integer."""
    try:
        v = int(str(value).strip()) if isinstance(value, str) else value
    except ValueError:
        v = None
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
        raise ValueError(f"seed = {value!r} is out of range; allowed: integers >= 0")
    return int(v)


def _inline_figures() -> None:
    """In IPython, show figures inline whatever MPLBACKEND says (``make book`` sets Agg), as
    "retina" PNGs: twice the pixels, displayed at the same size, so that they are sharp on a
    high-density screen."""
    try:
        from IPython import get_ipython
    except ImportError:
        return
    ip = get_ipython()
    if ip is not None:
        ip.run_line_magic("matplotlib", "inline")
        from matplotlib.figure import Figure
        from matplotlib_inline.backend_inline import set_matplotlib_formats

        set_matplotlib_formats("retina")
        png = ip.display_formatter.formatters["image/png"]
        png.for_type(Figure, _width_only(png.lookup_by_type(Figure)))


def _width_only(retina):
    """IPython's "retina" PNG formatter (twice the dpi, shown at half the pixel size) without
    the display height it also fixes, which squashes a figure when the page is narrower."""
    def formatter(fig):
        out = retina(fig)
        if out is None:                           # an empty figure
            return None
        data, meta = out
        return data, {"width": meta["width"]}
    return formatter


def setup(scenario_file=None, beaufort=None, seed=None) -> tuple[Scenario, int]:
    """Resolve a chapter's parameters and apply the plot style.

    In IPython it also switches matplotlib to the inline backend, so a plotting cell shows its
    figure once.  Each argument, when ``None``, falls back to an environment variable: ``SHIPEKF_SCENARIO``
    (path of a scenario TOML file), ``SHIPEKF_BEAUFORT`` (0-12) and ``SHIPEKF_SEED``
    (a non-negative integer); then to :meth:`shipekf.Scenario.paper` and the scenario's
    :func:`shipekf.study.simulation.representative_seed` (a run with an ordinary sensor-error
    draw, so that single-run figures show a typical run).  A Beaufort number
    is applied with :meth:`shipekf.Scenario.at_beaufort`, the rule the CLI and the sweep use too.

    Returns
    -------
    scenario : Scenario
    seed : int
    """
    _inline_figures()
    from shipekf.book import plots

    scenario_file = scenario_file if scenario_file is not None else os.environ.get(ENV_SCENARIO) or None
    beaufort = beaufort if beaufort is not None else os.environ.get(ENV_BEAUFORT) or None
    seed = seed if seed is not None else os.environ.get(ENV_SEED) or None

    scenario = Scenario.load(scenario_file) if scenario_file is not None else Scenario.paper()
    if beaufort is not None:
        scenario = scenario.at_beaufort(check_beaufort(beaufort, from_text=True))
    if seed is None:
        from shipekf.study.simulation import representative_seed
        seed = representative_seed(scenario)
    else:
        seed = _seed(seed)
    plots.set_style()
    return scenario, seed


PARALLEL_ENV = "SHIPEKF_BOOK_PARALLEL"
"""Set by :mod:`shipekf.book.execute` to the number of notebooks it runs at once."""


def workers(most: int = 2) -> int:
    """Worker processes for a notebook's own pool (a sweep): ``min(most, cores)``, or 1 while
    the book build runs several notebooks at once (:data:`PARALLEL_ENV`), whose kernels
    already share the cores; the results do not depend on it
    (``tests/test_sweep.py::test_workers_1_and_2_give_identical_tables``)."""
    if int(os.environ.get(PARALLEL_ENV, "1") or 1) > 1:
        return 1
    return max(1, min(int(most), os.cpu_count() or 1))


def glue(name: str, value, fmt: str | None = None):
    """``myst_nb.glue(name, value, display=False)`` for numbers that print cleanly.

    NumPy scalars become Python ``float``/``int``/``bool`` (NumPy 2 would print
    ``np.float64(...)`` and break ``{glue:text}`key:.2f```); with ``fmt`` the formatted string
    ``format(value, fmt)`` is glued instead.  MyST-NB re-reads a glued string that looks like a
    number (``"5.20"`` shows as ``5.2``), so for fixed decimals prefer gluing the float and
    putting the format in the role.  Returns ``None``, so a glue call never prints.
    """
    from myst_nb import glue as _glue

    if isinstance(value, np.generic):
        value = value.item()
    if fmt is not None:
        value = format(value, fmt)
    _glue(name, value, display=False)


def range_text(lo: float, hi: float, fmt: str) -> str:
    """"between 1.0 and 2.0" for prose, or just "1.0" when the two bounds print the same
    (``format(value, fmt)``), so that a page never puts "between" two equal numbers."""
    a, b = format(float(lo), fmt), format(float(hi), fmt)
    return a if a == b else f"between {a} and {b}"


def count_text(n: int, one: str, many: str, only: bool = False) -> str:
    """A count with its noun and verb for prose: "no seed has", "1 seed has", "3 seeds have"
    (``one`` = "seed has", ``many`` = "seeds have"); ``only`` puts "only" before a count
    above zero."""
    n = int(n)
    if n == 0:
        return f"no {one}"
    return ("only " if only else "") + f"{n} {one if n == 1 else many}"
