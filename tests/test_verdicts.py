"""Verdict rules and prose helpers of shipekf.study.verdicts: edge cases and rule boundaries."""
import math

import numpy as np
import pytest

from shipekf.study import verdicts as v

NAN = float("nan")


# --- prose helpers ---------------------------------------------------------------------------

@pytest.mark.parametrize("n, word", [(0, "seeds"), (1, "seed"), (2, "seeds"), (-1, "seeds"),
                                     (np.int64(1), "seed")])
def test_plural_only_one_is_singular(n, word):
    assert v.plural(n, "seed") == word


def test_plural_es_endings_and_explicit_form():
    assert v.plural(2, "bias") == "biases"
    assert v.plural(1, "bias") == "bias"
    assert v.plural(3, "box") == "boxes"
    assert v.plural(2, "axis", "axes") == "axes"
    assert v.plural(1, "axis", "axes") == "axis"


@pytest.mark.parametrize("bad", [1.5, "2", None, True])
def test_counts_must_be_integers(bad):
    with pytest.raises(TypeError, match="not an integer"):
        v.plural(bad, "seed")
    with pytest.raises(TypeError, match="not an integer"):
        v.ordinal(bad)


def test_number_word_words_below_ten_digits_from_ten():
    assert v.number_word(0) == "zero"
    assert v.number_word(3) == "three"
    assert v.number_word(9) == "nine"
    assert v.number_word(10) == "10"
    assert v.number_word(20) == "20"
    assert v.number_word(-2) == "-2"


def test_count_phrase_zero_one_many():
    assert v.count_phrase(0, "seed") == "no seeds"
    assert v.count_phrase(1, "seed") == "one seed"
    assert v.count_phrase(3, "bias") == "three biases"
    assert v.count_phrase(20, "seed") == "20 seeds"
    with pytest.raises(ValueError, match="negative"):
        v.count_phrase(-1, "seed")


@pytest.mark.parametrize("n, word", [(1, "first"), (2, "second"), (4, "fourth"), (6, "sixth"),
                                     (10, "tenth"), (11, "11th"), (12, "12th"), (13, "13th"),
                                     (21, "21st"), (22, "22nd"), (23, "23rd"), (101, "101st"),
                                     (111, "111th"), (112, "112th"), (np.int64(2), "second")])
def test_ordinal(n, word):
    assert v.ordinal(n) == word


def test_ordinal_rejects_non_ranks():
    for n in (0, -1):
        with pytest.raises(ValueError, match="not a rank"):
            v.ordinal(n)


def test_join_words_zero_one_two_many():
    assert v.join_words([]) == ""
    assert v.join_words(["a"]) == "a"
    assert v.join_words(["a", "b"]) == "a and b"
    assert v.join_words(["a", "b", "c"]) == "a, b and c"
    assert v.join_words(iter(["a", "b", "c", "d"]), "or") == "a, b, c or d"


def test_list_phrase_empty_single_many():
    assert v.list_phrase([], "in no sea", "at Beaufort {}") == "in no sea"
    assert v.list_phrase([2], "in no sea", "at Beaufort {}") == "at Beaufort 2"
    assert v.list_phrase([2, 3, 4, 5], "in no sea", "at Beaufort {}") == "at Beaufort 2, 3, 4, 5"
    assert v.list_phrase(np.array([9]), "none", "6 of 160, at Beaufort {}") == "6 of 160, at Beaufort 9"


def test_compare_word_sides_tie_and_nan():
    assert v.compare_word(0.01) == "larger"
    assert v.compare_word(-0.01) == "smaller"
    assert v.compare_word(0.0) == "the same"
    assert v.compare_word(2.0, 3.0, more="worse", less="better") == "better"
    assert v.compare_word(3.0, 3.0, same="equal") == "equal"
    with pytest.raises(ValueError, match="not finite"):
        v.compare_word(NAN)
    with pytest.raises(ValueError, match="not finite"):
        v.compare_word(1.0, math.inf)


# --- rules -----------------------------------------------------------------------------------

def test_holds_takes_numpy_booleans():
    assert v.holds(True) == v.HOLDS == "holds"
    assert v.holds(np.bool_(False)) == v.DOES_NOT_HOLD == "does not hold"
    assert v.holds(np.array([True, True]).all()) == "holds"


def test_interval_above_verdict_boundary_is_strict():
    assert v.interval_above_verdict(1e-9) == "holds"
    assert v.interval_above_verdict(0.0) == "does not hold"      # an interval reaching 0 does not support it
    assert v.interval_above_verdict(-0.1) == "does not hold"
    assert v.interval_above_verdict(0.3, threshold=0.3) == "does not hold"
    with pytest.raises(ValueError):
        v.interval_above_verdict(NAN)


def test_in_band_includes_both_ends_and_equal_bounds():
    assert v.in_band(30.0, 30.0, 50.0) and v.in_band(50.0, 30.0, 50.0) and v.in_band(40.0, 30.0, 50.0)
    assert not v.in_band(29.999, 30.0, 50.0) and not v.in_band(50.001, 30.0, 50.0)
    assert v.in_band(5.0, 5.0, 5.0) and not v.in_band(5.1, 5.0, 5.0)
    with pytest.raises(ValueError, match="empty"):
        v.in_band(40.0, 50.0, 30.0)
    with pytest.raises(ValueError):
        v.in_band(NAN, 30.0, 50.0)


def test_percent_below_is_strict_and_counts_nan_as_not_below():
    assert v.percent_below([0.1, 0.2, 0.29], 0.3) == 100.0
    assert v.percent_below([0.1, 0.3], 0.3) == 50.0               # equal to the bound is not below
    assert v.percent_below([0.4, 0.5], 0.3) == 0.0
    assert v.percent_below([0.1, NAN], 0.3) == 50.0
    assert v.percent_below(np.array([[0.1, 0.5]]), 0.3) == 50.0
    with pytest.raises(ValueError, match="empty"):
        v.percent_below([], 0.3)


@pytest.mark.parametrize("whole, settled, verdict", [
    (100.0, 100.0, "holds"),
    (95.0, 100.0, "depends on whether the start-up transient is counted"),
    (0.0, 100.0, "depends on whether the start-up transient is counted"),   # settled is checked first
    (0.0, 95.0, "does not hold"),
    (0.0, 0.0, "does not hold"),
    (5.0, 95.0, "depends on the seed"),
    (99.9, 99.9, "depends on the seed"),
])
def test_share_verdict(whole, settled, verdict):
    assert v.share_verdict(whole, settled) == verdict


def test_share_verdict_rejects_non_percentages():
    for args in ((101.0, 100.0), (-1.0, 0.0), (NAN, 100.0)):
        with pytest.raises(ValueError):
            v.share_verdict(*args)


@pytest.mark.parametrize("worst, settled, verdict", [
    (0.49, 0.2, "holds"),
    (0.5, 0.2, "depends on whether the start-up transient is counted"),     # "below" is strict
    (3.0, 0.49, "depends on whether the start-up transient is counted"),
    (3.0, 0.5, "does not hold"),
    (3.0, 0.7, "does not hold"),
])
def test_worst_case_verdict(worst, settled, verdict):
    assert v.worst_case_verdict(worst, settled, 0.5) == verdict


def test_worst_case_verdict_rejects_nan():
    with pytest.raises(ValueError):
        v.worst_case_verdict(NAN, 0.1, 0.5)


def test_bias_tracked_boundary_and_signs():
    # exact binary fractions, so that "equal to the bound" is exact: 0.25 * 0.5 == 0.125
    got = v.bias_tracked([0.124, 0.125, 0.5, -0.01], [0.5, 0.5, 0.5, -0.1], 0.25)
    np.testing.assert_array_equal(got, [True, False, False, True])
    assert v.bias_tracked([0.5], [0.5], 1.0).tolist() == [False]
    assert v.bias_tracked([0.0], [0.0], 0.2).tolist() == [False]    # a zero bias cannot be "tracked"
    with pytest.raises(ValueError, match="fraction"):
        v.bias_tracked([0.1], [0.1], 0.0)
    with pytest.raises(ValueError, match="shape"):
        v.bias_tracked([0.1, 0.2], [0.1], 0.2)
    with pytest.raises(ValueError, match="finite"):
        v.bias_tracked([NAN], [0.1], 0.2)


def test_tracking_phrase_all_none_some():
    axes = ("roll-rate", "pitch-rate", "yaw-rate")
    assert v.tracking_phrase(dict(zip(axes, (True, True, True)))) == "it holds on all three axes"
    assert v.tracking_phrase(dict(zip(axes, (False, False, False)))) == "it holds for none of them"
    assert (v.tracking_phrase(dict(zip(axes, np.array([True, True, False]))))
            == "it holds for the roll-rate and pitch-rate biases, not for the yaw-rate bias")
    assert (v.tracking_phrase(dict(zip(axes, (False, True, False))))
            == "it holds for the pitch-rate bias, not for the roll-rate and yaw-rate biases")
    assert v.tracking_phrase({"a": True, "b": True}) == "it holds on all two axes"


def test_tracking_phrase_one_axis_and_empty():
    assert v.tracking_phrase({"yaw-rate": True}) == "it holds on the one axis"
    assert v.tracking_phrase({"yaw-rate": False}) == "it does not hold for the yaw-rate bias"
    with pytest.raises(ValueError, match="empty"):
        v.tracking_phrase({})


def test_peak_lag_explanation_only_when_negative():
    assert v.peak_lag_explanation(-0.01).startswith("The EKF follows the accelerometer roll")
    assert v.peak_lag_explanation(0.0) == ""
    assert v.peak_lag_explanation(0.01) == ""


def test_intervals_overlap_touching_counts():
    assert v.intervals_overlap((0.0, 1.0), (1.0, 2.0))
    assert v.intervals_overlap((0.0, 3.0), (1.0, 2.0))
    assert v.intervals_overlap((1.0, 1.0), (1.0, 1.0))
    assert not v.intervals_overlap((0.0, 1.0), (1.0001, 2.0))
    assert not v.intervals_overlap((1.0001, 2.0), (0.0, 1.0))
    with pytest.raises(ValueError, match="lo <= hi"):
        v.intervals_overlap((1.0, 0.0), (2.0, 3.0))


def test_overlap_phrase():
    apart = [(0.02, 0.03), (0.10, 0.12), (0.30, 0.35)]
    assert v.overlap_phrase(apart, 20) == "The three intervals do not overlap, so 20 seeds are enough to rank"
    assert v.overlap_phrase(apart[:2], 5) == (
        "The two intervals do not overlap, so five seeds are enough to rank")
    # only the first and last overlap: any pair is enough
    assert v.overlap_phrase([(0.0, 0.5), (0.6, 0.7), (0.4, 0.45)], 20) == (
        "Some of these intervals overlap, so more seeds would be needed to rank")
    assert v.overlap_phrase([(0.0, 0.5), (0.5, 0.7)], 20) == (
        "These two intervals overlap, so more seeds would be needed to rank")
    with pytest.raises(ValueError, match="at least two"):
        v.overlap_phrase([(0.0, 1.0)], 20)
    with pytest.raises(ValueError):
        v.overlap_phrase([(0.0, NAN), (1.0, 2.0)], 20)


def test_consistency_verdict_threshold_passes():
    assert v.consistency_verdict([0.95, 0.9, 0.8]) == "passes the tests"
    assert v.consistency_verdict([0.95, 0.79, 0.9]) == "is not consistent"
    assert v.consistency_verdict(iter([0.5]), threshold=0.5) == "passes the tests"
    with pytest.raises(ValueError, match="empty"):
        v.consistency_verdict([])
    with pytest.raises(ValueError):
        v.consistency_verdict([0.9, NAN])


@pytest.mark.parametrize("ratio, text", [
    (127.57, "over-confident: its covariance is about 128 times too small"),
    (0.12649, "pessimistic: its covariance is about 8 times too large"),
    (0.0026562, "pessimistic: its covariance is about 376 times too large"),
    (1.5, "over-confident: its covariance is about 2 times too small"),
    (1.0 / 1.5, "pessimistic: its covariance is about 2 times too large"),
    (1.4677, "about consistent: its covariance is right to within a factor of 1.5"),
    (1.0, "about consistent: its covariance is right to within a factor of 1.5"),
    (0.9697, "about consistent: its covariance is right to within a factor of 1.5"),
])
def test_covariance_direction(ratio, text):
    assert v.covariance_direction(ratio) == text


def test_covariance_direction_rejects_non_positive():
    for r in (0.0, -1.0, NAN):
        with pytest.raises(ValueError):
            v.covariance_direction(r)


@pytest.mark.parametrize("value, word", [(2.01, "overconfident"), (2.0, "about consistent"),
                                         (1.0, "about consistent"), (0.5, "about consistent"),
                                         (0.49, "cautious"), (0.0, "cautious")])
def test_nees_word_bounds_read_as_consistent(value, word):
    assert v.nees_word(value) == word


def test_nees_word_rejects_nan():
    with pytest.raises(ValueError):
        v.nees_word(NAN)


def test_lead_phrase_ahead_tie_behind():
    others = {"VQF": 0.31, "CF": 0.5}
    assert v.lead_phrase(0.3, others) == "which puts it ahead of every other filter here"
    assert v.lead_phrase(0.31, others) == "level with the VQF (0.31 deg)"
    assert v.lead_phrase(0.4, others) == "still behind the VQF (0.31 deg)"
    with pytest.raises(ValueError, match="empty"):
        v.lead_phrase(0.3, {})


@pytest.mark.parametrize("value, word", [(1.01, "worse"), (1.0, "hardly better"), (0.9, "hardly better"),
                                         (0.89, "better")])
def test_change_word(value, word):
    assert v.change_word(value, 1.0) == word


def test_change_word_checks_inputs():
    with pytest.raises(ValueError):
        v.change_word(1.0, 0.0)
    with pytest.raises(ValueError):
        v.change_word(1.0, 1.0, small=1.0)


def test_vqf_rest_phrase_factor_is_strict():
    assert v.vqf_rest_phrase(2.1, 1.0, 8.4).startswith("is far worse. Its rest detector")
    assert "marks 8 % of this record as rest" in v.vqf_rest_phrase(2.1, 1.0, 8.4)
    assert v.vqf_rest_phrase(2.0, 1.0, 0.0) == (
        "is not much worse here; its rest detector marks 0 % of the record as rest")


def test_wins_phrase_all_none_one_some():
    assert v.wins_phrase({"02": "VQF", "10": "VQF"}, "VQF") == "wins every trial"
    assert v.wins_phrase({"02": "EKF", "10": "CF"}, "VQF") == "wins no trial"
    assert v.wins_phrase({"02": "VQF", "10": "CF"}, "VQF") == "wins trial 02"
    assert v.wins_phrase({"02": "VQF", "10": "VQF", "15": "CF"}, "VQF") == "wins trials 02 and 10"
    with pytest.raises(ValueError):
        v.wins_phrase({}, "VQF")


def test_ranks_phrase():
    assert v.ranks_phrase([2]) == "second"
    assert v.ranks_phrase([2, 2]) == "second on both"
    assert v.ranks_phrase([np.int64(1), np.int64(1), np.int64(1)]) == "first on all three"
    assert v.ranks_phrase([2, 4]) == "second and fourth"
    assert v.ranks_phrase([1, 2, 2]) == "first, second and second"
    with pytest.raises(ValueError):
        v.ranks_phrase([])
    with pytest.raises(ValueError):
        v.ranks_phrase([0, 1])


def test_ahead_phrase():
    assert v.ahead_phrase(["Madgwick", "Mahony", "the CF"]) == "ahead of Madgwick, Mahony and the CF"
    assert v.ahead_phrase(["Mahony"]) == "ahead of Mahony"
    assert v.ahead_phrase([]) == "behind the other filters"
    assert v.ahead_phrase([], none="last") == "last"


def test_module_imports_no_plotting():
    import subprocess
    import sys
    code = "import shipekf.study.verdicts, sys; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_nees_runs_phrases_read_the_interval_and_the_target():
    assert v.nees_runs_phrases(0.01, 0.2, 0.0, 0.9) == {
        "word": "pessimistic", "on_average": "lies below 1: pessimistic on average", "verdict": "not met"}
    assert v.nees_runs_phrases(1.1, 2.5, 0.5, 0.9)["word"] == "over-confident"
    both = v.nees_runs_phrases(0.8, 1.0, 0.9, 0.9)            # 1 at the edge, the target met at it
    assert both["word"] == "consistent on average" and both["verdict"] == "met"
    assert v.nees_runs_phrases(0.8, 1.2, 0.8999, 0.9)["verdict"] == "not met"
    for args, match in (((1.2, 0.8, 0.5, 0.9), "run_lo"), ((0.8, 1.2, 1.5, 0.9), "inside"),
                        ((0.8, float("nan"), 0.5, 0.9), "run_hi"), ((0.8, 1.2, 0.5, -0.1), "target_inside")):
        with pytest.raises(ValueError, match=match):
            v.nees_runs_phrases(*args)


def test_paired_word_reads_the_interval_of_the_difference():
    assert v.paired_word(-0.024, -0.009) == "better than"
    assert v.paired_word(0.001, 0.02) == "worse than"
    assert v.paired_word(-0.003, 0.010) == "not distinguishable from"
    assert v.paired_word(-0.01, 0.0) == "not distinguishable from"     # reaching 0 decides nothing
    for args in ((0.2, 0.1), (NAN, 0.1)):
        with pytest.raises(ValueError, match="diff_"):
            v.paired_word(*args)
