"""The figures module: one colour per estimator, one ``__all__``, one tick formatter."""
from __future__ import annotations

import inspect
import re

import numpy as np
import pytest

plots = pytest.importorskip("shipekf.book.plots")


@pytest.mark.parametrize("aliases", [("EKF", "ekf", "EKF estimate"), ("CF", "cf", "complementary filter"),
                                     ("accelerometer", "accel", "acc", "accelerometer tilt"),
                                     ("VQF", "vqf"), ("Madgwick", "madgwick"), ("Mahony", "mahony")])
def test_every_label_of_an_estimator_gets_its_one_colour(aliases):
    colours = {plots.estimator_color(a) for a in aliases}
    assert colours == {plots.ESTIMATOR_COLORS[aliases[0]]}


def test_estimators_have_distinct_colours_and_the_ekf_is_green_everywhere():
    values = list(plots.ESTIMATOR_COLORS.values())
    assert len(set(values)) == len(values)
    assert plots.EKF_COLOR == plots.ESTIMATOR_COLORS["EKF"] == plots.estimator_color("ekf")
    assert plots.COLORS["truth"] not in values        # the truth is never drawn like an estimate
    for sweep_label in plots.SEA_ESTIMATORS:
        assert plots.estimator_color(sweep_label) in values


def test_a_setting_of_an_estimator_keeps_its_colour_but_a_listed_variant_has_its_own():
    assert plots.estimator_color("VQF, rest detection off") == plots.ESTIMATOR_COLORS["VQF"]
    assert plots.estimator_color("EKF, adaptive R") == plots.ESTIMATOR_COLORS["EKF, adaptive R"]
    assert plots.estimator_color("EKF, adaptive R") != plots.EKF_COLOR


def test_unknown_labels_get_spare_colours_that_no_estimator_uses():
    spare = {plots.estimator_color("some other filter", k) for k in range(4)}
    assert len(spare) == 4 and not spare & set(plots.ESTIMATOR_COLORS.values())


def test_one_all_listing_only_what_exists_and_every_figure():
    src = inspect.getsource(plots)
    assert len(re.findall(r"^__all__", src, flags=re.M)) == 1
    assert all(hasattr(plots, n) for n in plots.__all__)
    figures = {n for n, f in vars(plots).items() if n.endswith("_figure") and callable(f)}
    assert figures <= set(plots.__all__)
    assert src.count("FuncFormatter(") == 2          # inside _plain_log_ticks only


def test_plain_log_ticks_labels_decades_and_2_3_5():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.set_yscale("log")
    plots._plain_log_ticks(ax.yaxis, minor=True)
    major, minor = ax.yaxis.get_major_formatter(), ax.yaxis.get_minor_formatter()
    assert [major(v, 0) for v in (0.1, 1.0, 10.0)] == ["0.1", "1", "10"]
    assert [minor(v, 0) for v in (0.2, 3.0, 50.0, 4.0, 70.0)] == ["0.2", "3", "50", "", ""]
    plt.close(fig)
    assert np.isfinite(plots.DPI)


def test_a_second_setting_of_an_estimator_is_hatched_in_grouped_bars():
    import pandas as pd
    from shipekf.book import plots
    t = pd.DataFrame({"VQF": [1.0, 2.0], "VQF, rest detection off": [1.5, 2.5], "CF": [3.0, 1.0]}, index=["a", "b"])
    fig = plots.grouped_bar_figure(t, "x", legend_below=True)
    bars = [p for p in fig.axes[0].patches]
    hatches = [b.get_hatch() for b in bars]
    assert hatches[:2] == [None, None] and hatches[2:4] == ["///", "///"] and hatches[4:] == [None, None]
    assert bars[0].get_facecolor() == bars[2].get_facecolor()
    plots.close_all()


def test_a_third_setting_of_an_estimator_gets_a_hatch_of_its_own():
    import pandas as pd
    from shipekf.book import plots
    t = pd.DataFrame({"MEKF, a": [1.0], "MEKF, b": [2.0], "MEKF, c": [3.0]}, index=["g"])
    fig = plots.grouped_bar_figure(t, "x")
    hatches = [b.get_hatch() for b in fig.axes[0].patches]
    assert hatches[0] is None and hatches[1] == "///" and hatches[2] not in (None, "///")
    plots.close_all()
