"""Verdicts on the paper's claims, and the words the chapters build them from.

The chapters measure numbers; this module holds the rules that turn them into the text the
book glues: the verdict on each of the paper's claims ("holds", "does not hold", "depends on
..."), which the book's claims page collects, and the short phrases around the numbers (ordinal
ranks, singular or plural nouns, lists of Beaufort numbers, "larger" or "smaller").

Two kinds of function live here:

* **Prose helpers**, generic: :func:`plural`, :func:`number_word`, :func:`count_phrase`,
  :func:`ordinal`, :func:`join_words`, :func:`list_phrase`, :func:`compare_word`.  They handle
  the zero, one and equal cases (no item, a single item, a tie) on purpose.
* **Rules**, one per decision the book makes, named after it: :func:`worst_case_verdict`,
  :func:`share_verdict`, :func:`interval_above_verdict`, :func:`bias_tracked`,
  :func:`covariance_direction`, :func:`nees_word`, ...  Their thresholds are arguments, and a
  value *at* a threshold is treated as stated in each docstring.  A NaN, which would silently
  fail every comparison, raises ``ValueError`` instead.

Pure text and numerics: nothing here plots, simulates or reads files.
"""
from __future__ import annotations

import itertools
import math
import operator
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

HOLDS = "holds"
DOES_NOT_HOLD = "does not hold"
DEPENDS_ON_TRANSIENT = "depends on whether the start-up transient is counted"
DEPENDS_ON_SEED = "depends on the seed"

_NUMBER_WORDS = ("zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine")
_ORDINAL_WORDS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth",
                  "ninth", "tenth")


# ---------------------------------------------------------------------------------------------
# checks

def _count(name: str, n) -> int:
    """``n`` as an ``int`` (NumPy integers accepted), or ``TypeError`` (bools, floats, strings)."""
    if isinstance(n, bool):
        raise TypeError(f"{name} = {n!r} is not an integer")
    try:
        return operator.index(n)
    except TypeError:
        raise TypeError(f"{name} = {n!r} is not an integer") from None


def _number(name: str, value) -> float:
    """``value`` as a finite ``float``, or ``ValueError``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} = {value!r} is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r} is not finite; no verdict can be drawn from it")
    return v


# ---------------------------------------------------------------------------------------------
# prose helpers

def plural(n, singular: str, plural_form: str | None = None) -> str:
    """The noun that goes with a count: singular for exactly one, plural otherwise.

    Parameters
    ----------
    n : int
        The count (any integer; 0 takes the plural, as in "0 seeds").
    singular : str
        The noun for one ("seed", "bias").
    plural_form : str, optional
        The noun for any other count.  Default: ``singular`` + "es" after s, x, z, ch or sh
        ("biases"), else + "s" ("seeds").

    Returns
    -------
    str
        ``singular`` if ``n == 1``, else the plural.
    """
    n = _count("n", n)
    if n == 1:
        return singular
    if plural_form is not None:
        return plural_form
    return singular + ("es" if singular.endswith(("s", "x", "z", "ch", "sh")) else "s")


def number_word(n) -> str:
    """A count as the book writes it: a word from zero to nine, digits from 10 on.

    Parameters
    ----------
    n : int
        The count (dimensionless).  Negative counts are written in digits.

    Returns
    -------
    str
        "zero" ... "nine", or ``str(n)``.
    """
    n = _count("n", n)
    return _NUMBER_WORDS[n] if 0 <= n < len(_NUMBER_WORDS) else str(n)


def count_phrase(n, noun: str, plural_form: str | None = None) -> str:
    """A count and its noun: "no seeds", "one seed", "three seeds", "20 seeds".

    Parameters
    ----------
    n : int
        The count, >= 0.
    noun, plural_form : str
        As in :func:`plural`.

    Returns
    -------
    str
        "no <plural>" for 0, else :func:`number_word` and :func:`plural`.
    """
    n = _count("n", n)
    if n < 0:
        raise ValueError(f"n = {n} is negative; a count is >= 0")
    word = "no" if n == 0 else number_word(n)
    return f"{word} {plural(n, noun, plural_form)}"


def ordinal(n) -> str:
    """A rank as the book writes it: "first" ... "tenth", then "11th", "21st", "102nd".

    Parameters
    ----------
    n : int
        The rank, >= 1 (1 = best).

    Returns
    -------
    str
        The ordinal word or, from 11 on, the number with its English suffix.
    """
    n = _count("n", n)
    if n < 1:
        raise ValueError(f"n = {n} is not a rank; ranks start at 1")
    if n <= len(_ORDINAL_WORDS):
        return _ORDINAL_WORDS[n - 1]
    suffix = "th" if n % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def join_words(words: Iterable[str], conjunction: str = "and") -> str:
    """Words as an English list: "a", "a and b", "a, b and c" (no serial comma).

    Parameters
    ----------
    words : iterable of str
        The items, in order.  None gives "".
    conjunction : str
        The word before the last item.

    Returns
    -------
    str
    """
    words = [str(w) for w in words]
    if len(words) < 2:
        return "".join(words)
    return ", ".join(words[:-1]) + f" {conjunction} " + words[-1]


def list_phrase(items: Iterable, none: str, template: str, sep: str = ", ") -> str:
    """A phrase about a list that may be empty, such as the seas where a rule fails.

    Parameters
    ----------
    items : iterable
        The items (Beaufort numbers, say), already sorted.
    none : str
        The phrase when there is no item ("in no sea of the sweep").
    template : str
        The phrase otherwise, with one ``{}`` for the items ("at Beaufort {}").
    sep : str
        Between the items.

    Returns
    -------
    str
        ``none``, or ``template`` with the items joined by ``sep``.
    """
    items = [str(i) for i in items]
    return template.format(sep.join(items)) if items else none


def compare_word(value, reference=0.0, more: str = "larger", less: str = "smaller",
                 same: str = "the same") -> str:
    """The word for how a value compares with a reference.

    Parameters
    ----------
    value, reference : float
        Two values in the same unit (reference 0: the sign of ``value``).
    more, less, same : str
        The words for ``value > reference``, ``value < reference`` and a tie.

    Returns
    -------
    str
    """
    v, r = _number("value", value), _number("reference", reference)
    return more if v > r else (less if v < r else same)


# ---------------------------------------------------------------------------------------------
# verdict rules

def holds(condition) -> str:
    """The verdict on a claim whose test is one yes/no condition.

    Parameters
    ----------
    condition : bool
        Whether the measurement meets the claim (NumPy booleans accepted).

    Returns
    -------
    str
        "holds" or "does not hold".
    """
    return HOLDS if bool(condition) else DOES_NOT_HOLD


def interval_above_verdict(ci_lo, threshold=0.0) -> str:
    """Verdict on a claim that a quantity is larger than ``threshold``, from its interval.

    The claim holds only when the whole confidence interval lies above the threshold, i.e.
    its lower end is strictly greater; an interval that reaches it does not support the claim.

    Parameters
    ----------
    ci_lo : float
        Lower end of the confidence interval of the quantity (its unit, e.g. deg).
    threshold : float
        The value the claim says it exceeds (same unit).

    Returns
    -------
    str
        "holds" or "does not hold".
    """
    return holds(_number("ci_lo", ci_lo) > _number("threshold", threshold))


def in_band(value, lo, hi) -> bool:
    """Whether a value lies in a claimed band, both ends included (30-50 % holds at 30 and 50).

    Parameters
    ----------
    value, lo, hi : float
        The value and the band's ends, in one unit (e.g. %); ``lo <= hi``.

    Returns
    -------
    bool
    """
    v, lo, hi = _number("value", value), _number("lo", lo), _number("hi", hi)
    if lo > hi:
        raise ValueError(f"band [{lo}, {hi}] is empty: lo > hi")
    return lo <= v <= hi


def percent_below(values, bound) -> float:
    """Share of runs whose value is strictly below a bound.

    Parameters
    ----------
    values : array_like
        One value per run (e.g. the largest absolute error of each seed, deg).  A NaN counts as
        not below.
    bound : float
        The bound (same unit).

    Returns
    -------
    float
        Percentage of the runs, in [0, 100].
    """
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0:
        raise ValueError("values is empty; a share of no runs is undefined")
    return float(100 * np.mean(v < _number("bound", bound)))


def share_verdict(pct_whole, pct_settled) -> str:
    """Verdict on a bound claimed for every run, from the share of runs that meet it.

    Parameters
    ----------
    pct_whole : float
        Percentage of runs within the bound over the whole record (see :func:`percent_below`).
    pct_settled : float
        Percentage of runs within it after the start-up transient.

    Returns
    -------
    str
        "holds" if every run meets it (100 %); else "depends on whether the start-up
        transient is counted" if every run meets it once settled; else "does not hold" if no
        run meets it (0 %); else "depends on the seed".
    """
    whole, settled = _number("pct_whole", pct_whole), _number("pct_settled", pct_settled)
    for name, p in (("pct_whole", whole), ("pct_settled", settled)):
        if not 0.0 <= p <= 100.0:
            raise ValueError(f"{name} = {p} is not a percentage in [0, 100]")
    if whole == 100.0:
        return HOLDS
    if settled == 100.0:
        return DEPENDS_ON_TRANSIENT
    if whole == 0.0:
        return DOES_NOT_HOLD
    return DEPENDS_ON_SEED


def worst_case_verdict(worst, worst_settled, bound) -> str:
    """Verdict on a bound claimed for the error, from the worst run.

    Parameters
    ----------
    worst : float
        Largest absolute error over all runs and the whole record (e.g. deg).
    worst_settled : float
        The same after the start-up transient (same unit).
    bound : float
        The claimed bound (same unit).  "Below" is strict: an error equal to it fails.

    Returns
    -------
    str
        "holds" if ``worst < bound``; else "depends on whether the start-up transient is
        counted" if ``worst_settled < bound``; else "does not hold".
    """
    worst, settled = _number("worst", worst), _number("worst_settled", worst_settled)
    bound = _number("bound", bound)
    if worst < bound:
        return HOLDS
    return DEPENDS_ON_TRANSIENT if settled < bound else DOES_NOT_HOLD


def bias_tracked(final_error, true_bias, fraction) -> np.ndarray:
    """Whether the filter tracks a gyro bias: its final error is below a fraction of it.

    Parameters
    ----------
    final_error : array_like
        Absolute final bias error per axis (deg/s, or any rate unit).
    true_bias : array_like
        Absolute true bias per axis (same unit and shape).
    fraction : float
        In (0, 1].  An error equal to ``fraction * |true bias|`` is not tracked.

    Returns
    -------
    ndarray of bool
        One entry per axis.
    """
    f = _number("fraction", fraction)
    if not 0.0 < f <= 1.0:
        raise ValueError(f"fraction = {f} must be in (0, 1]")
    err = np.abs(np.asarray(final_error, dtype=float))
    true = np.abs(np.asarray(true_bias, dtype=float))
    if err.shape != true.shape:
        raise ValueError(f"final_error {err.shape} and true_bias {true.shape} differ in shape")
    if not (np.isfinite(err).all() and np.isfinite(true).all()):
        raise ValueError("final_error and true_bias must be finite")
    return err < f * true


def tracking_phrase(tracked: Mapping[str, bool], noun: str = "bias") -> str:
    """Which of the axes a per-axis claim holds for, as a clause.

    Parameters
    ----------
    tracked : mapping of str -> bool
        Axis name ("roll-rate") -> whether the claim holds on it, in the order to name them.
    noun : str
        What each axis carries ("bias"; plural by :func:`plural`).

    Returns
    -------
    str
        "it holds on all three axes", "it holds for none of them", or "it holds for the
        roll-rate and pitch-rate biases, not for the yaw-rate bias".  With one axis: "it
        holds on the one axis" or "it does not hold for the <axis> <noun>".
    """
    if not tracked:
        raise ValueError("tracked is empty: no axis to state the claim for")
    yes = [k for k, v in tracked.items() if v]
    no = [k for k, v in tracked.items() if not v]
    if not no:
        if len(yes) == 1:
            return "it holds on the one axis"
        return f"it holds on all {number_word(len(yes))} axes"
    if not yes:
        return f"it does not hold for the {no[0]} {noun}" if len(no) == 1 else "it holds for none of them"
    return (f"it holds for the {join_words(yes)} {plural(len(yes), noun)}, "
            f"not for the {join_words(no)} {plural(len(no), noun)}")


def peak_lag_explanation(mean_excess) -> str:
    """The sentence that explains a negative mean of abs(EKF) - abs(true) at the roll peaks, if one is due.

    Parameters
    ----------
    mean_excess : float
        Mean over the peaks of abs(estimate) - abs(truth) (deg).

    Returns
    -------
    str
        The low-pass lag explanation when ``mean_excess < 0``, else "" (nothing to explain).
    """
    if _number("mean_excess", mean_excess) < 0:
        return ("The EKF follows the accelerometer roll in part, and that roll is late by the "
                "low-pass delay, so at a true peak the estimate has not quite reached it.")
    return ""


def intervals_overlap(a: Sequence[float], b: Sequence[float]) -> bool:
    """Whether two intervals overlap; intervals that touch at one end count as overlapping.

    Parameters
    ----------
    a, b : tuple of float
        Two intervals in one unit, ``lo <= hi``.

    Returns
    -------
    bool
    """
    (alo, ahi), (blo, bhi) = ([_number("lo", x[0]), _number("hi", x[1])] for x in (a, b))
    if alo > ahi or blo > bhi:
        raise ValueError(f"intervals {tuple(a)} and {tuple(b)} must have lo <= hi")
    return not (ahi < blo or bhi < alo)


def overlap_phrase(intervals: Sequence[Sequence[float]], n_seeds) -> str:
    """Whether confidence intervals of several methods separate them, as a clause.

    The clause is followed in the text by "the <methods> there" (it ends in "to rank").

    Parameters
    ----------
    intervals : sequence of tuple of float
        One confidence interval per method, at least two, in one unit (e.g. deg).
    n_seeds : int
        Number of seeds each interval is built from.

    Returns
    -------
    str
        "Some of these intervals overlap, so more seeds would be needed to rank" (for two
        intervals: "These two intervals overlap, ...") if any pair overlaps
        (:func:`intervals_overlap`), else "The three intervals do not overlap, so 20 seeds
        are enough to rank".
    """
    intervals = list(intervals)
    if len(intervals) < 2:
        raise ValueError(f"{len(intervals)} interval(s): at least two are needed to rank")
    n_seeds = _count("n_seeds", n_seeds)
    if any(intervals_overlap(a, b) for a, b in itertools.combinations(intervals, 2)):
        which = "These two intervals overlap" if len(intervals) == 2 else "Some of these intervals overlap"
        return f"{which}, so more seeds would be needed to rank"
    verb = "is" if n_seeds == 1 else "are"
    return (f"The {number_word(len(intervals))} intervals do not overlap, so "
            f"{count_phrase(n_seeds, 'seed')} {verb} enough to rank")


def consistency_verdict(inside_fractions: Iterable[float], threshold=0.8) -> str:
    """Verdict on a filter's consistency from the NEES/NIS tests.

    Parameters
    ----------
    inside_fractions : iterable of float
        For each test, the fraction of steps inside its 95 % bounds, in [0, 1].
    threshold : float
        The fraction every test must reach.  A test exactly at it passes.

    Returns
    -------
    str
        "passes the tests" if every fraction is >= ``threshold``, else "is not consistent".
    """
    f = [_number("inside fraction", x) for x in inside_fractions]
    if not f:
        raise ValueError("inside_fractions is empty: no test to judge")
    return "is not consistent" if min(f) < _number("threshold", threshold) else "passes the tests"


def covariance_direction(ratio) -> str:
    """Which way a filter's covariance is wrong, from the ratio of its NEES (or NIS) to its dof.

    Parameters
    ----------
    ratio : float
        Mean NEES (or NIS) divided by its degrees of freedom, > 0 (1 = consistent).

    Returns
    -------
    str
        "over-confident: its covariance is about N times too small" for ``ratio >= 1.5``,
        "pessimistic: its covariance is about N times too large" for ``ratio <= 1/1.5``, with
        N the factor rounded to an integer; between them, where N would round to 1, "about
        consistent: its covariance is right to within a factor of 1.5".
    """
    r = _number("ratio", ratio)
    if r <= 0:
        raise ValueError(f"ratio = {r} must be > 0")
    factor = r if r >= 1.0 else 1.0 / r
    if round(factor) <= 1:
        return "about consistent: its covariance is right to within a factor of 1.5"
    if r < 1.0:
        return f"pessimistic: its covariance is about {factor:.0f} times too large"
    return f"over-confident: its covariance is about {factor:.0f} times too small"


def nees_word(nees_per_dof, hi=2.0, lo=0.5) -> str:
    """How a mean NEES per degree of freedom reads.

    Parameters
    ----------
    nees_per_dof : float
        Mean NEES divided by its degrees of freedom (1 = consistent).
    hi, lo : float
        Above ``hi`` the filter is over-confident, below ``lo`` cautious; the bounds
        themselves read as about consistent.

    Returns
    -------
    str
        "overconfident", "cautious" or "about consistent".
    """
    v = _number("nees_per_dof", nees_per_dof)
    return "overconfident" if v > hi else ("cautious" if v < lo else "about consistent")


def lead_phrase(value, others: Mapping[str, float], unit: str = "deg") -> str:
    """Where a method's score puts it among other methods (lower is better), as a clause.

    Parameters
    ----------
    value : float
        The method's score (e.g. roll RMSE, deg).
    others : mapping of str -> float
        The other methods' scores, by name (same unit), at least one.
    unit : str
        Unit printed after the best other score.

    Returns
    -------
    str
        "which puts it ahead of every other filter here" if ``value`` is strictly below all
        of them; on a tie with the best, "level with the <name> (<score> deg)"; else "still
        behind the <name> (<score> deg)", naming the best of the others.
    """
    v = _number("value", value)
    scores = {k: _number(f"others[{k!r}]", s) for k, s in others.items()}
    if not scores:
        raise ValueError("others is empty: nothing to rank against")
    best = min(scores, key=scores.get)
    if v < scores[best]:
        return "which puts it ahead of every other filter here"
    where = "level with" if v == scores[best] else "still behind"
    return f"{where} the {best} ({scores[best]:.2f} {unit})"


def change_word(value, reference, small=0.1) -> str:
    """How a score compares with a reference score, lower being better.

    Parameters
    ----------
    value, reference : float
        The score and the reference (e.g. roll RMSE, deg), reference > 0.
    small : float
        Relative improvement, in [0, 1), up to which "better" reads as "hardly better".

    Returns
    -------
    str
        "worse" if ``value > reference``; "hardly better" if ``value`` is at most ``small``
        (relative) below it, a tie included; "better" otherwise.
    """
    v, ref, s = _number("value", value), _number("reference", reference), _number("small", small)
    if ref <= 0 or not 0.0 <= s < 1.0:
        raise ValueError(f"reference = {ref} must be > 0 and small = {s} in [0, 1)")
    if v > ref:
        return "worse"
    return "hardly better" if v >= ref * (1.0 - s) else "better"


def vqf_rest_phrase(roll_default, roll_no_rest, rest_pct, factor=2.0) -> str:
    """What VQF's rest detection does on a ship record, from its roll RMSE with and without it.

    Parameters
    ----------
    roll_default : float
        Roll RMSE of VQF with its default settings (deg).
    roll_no_rest : float
        Roll RMSE with rest detection off (deg).
    rest_pct : float
        Share of the record the rest detector marks as rest (%).
    factor : float
        Rest detection "breaks" VQF when its RMSE exceeds ``factor`` times the RMSE without
        it (strictly).

    Returns
    -------
    str
        A clause following "VQF with its defaults (... deg)".
    """
    d, n = _number("roll_default", roll_default), _number("roll_no_rest", roll_no_rest)
    pct, f = _number("rest_pct", rest_pct), _number("factor", factor)
    if d > f * n:
        return ("is far worse. Its rest detector (gyro below 2 deg/s and a steady accelerometer for "
                f"1.5 s) marks {pct:.0f} % of this record as rest, at the slow turning points of the "
                "roll; it then learns the ship's rotation as gyro bias and tilts accordingly")
    return f"is not much worse here; its rest detector marks {pct:.0f} % of the record as rest"


def wins_phrase(winners: Mapping[str, str], name: str) -> str:
    """Which trials a method wins, as a verb phrase.

    Parameters
    ----------
    winners : mapping of str -> str
        Trial label -> name of the method that wins it, at least one trial.
    name : str
        The method.

    Returns
    -------
    str
        "wins every trial", "wins no trial", "wins trial 02" or "wins trials 02 and 10".
    """
    if not winners:
        raise ValueError("winners is empty: no trial to win")
    won = [t for t, w in winners.items() if w == name]
    if len(won) == len(winners):
        return "wins every trial"
    if not won:
        return "wins no trial"
    return f"wins {plural(len(won), 'trial')} {join_words(won)}"


def ranks_phrase(ranks: Sequence[int]) -> str:
    """A method's ranks on several trials: "first on both", "second and fourth".

    Parameters
    ----------
    ranks : sequence of int
        The rank on each trial (1 = best), at least one.

    Returns
    -------
    str
        The ordinal for one trial; when all ranks agree, "<ordinal> on both" (two trials) or
        "<ordinal> on all <n>"; else the ordinals joined by :func:`join_words`.
    """
    words = [ordinal(r) for r in ranks]
    if not words:
        raise ValueError("ranks is empty")
    if len(words) == 1:
        return words[0]
    if len(set(words)) == 1:
        return f"{words[0]} on both" if len(words) == 2 else f"{words[0]} on all {number_word(len(words))}"
    return join_words(words)


def ahead_phrase(names: Sequence[str], none: str = "behind the other filters") -> str:
    """The methods a method beats, as a phrase: "ahead of Madgwick, Mahony and the CF".

    Parameters
    ----------
    names : sequence of str
        The methods it beats, as they should read (with an article where one is needed).
    none : str
        The phrase when it beats none of them.

    Returns
    -------
    str
    """
    names = list(names)
    return "ahead of " + join_words(names) if names else none


def nees_runs_phrases(run_lo, run_hi, inside, target_inside) -> dict:
    """The words of a NEES test over M runs (:func:`shipekf.study.consistency.runs_summary`).

    Parameters
    ----------
    run_lo, run_hi : float
        The 95 % interval of the per-run mean NEES per degree of freedom (1 = consistent).
    inside : float
        Fraction of the steps at which the M-run average is inside its band, in [0, 1].
    target_inside : float
        The fraction the target asks for, in [0, 1]; a value at it meets it.

    Returns
    -------
    dict
        ``word``: "pessimistic" (the interval below 1), "over-confident" (above 1) or
        "consistent on average" (it contains 1); ``on_average``: the same as a clause about
        the interval ("contains 1: consistent on average", ...); ``verdict``: "met" or
        "not met".
    """
    lo, hi = _number("run_lo", run_lo), _number("run_hi", run_hi)
    if lo > hi:
        raise ValueError(f"run_lo = {lo} is above run_hi = {hi}")
    inside, target = _number("inside", inside), _number("target_inside", target_inside)
    for name, v in (("inside", inside), ("target_inside", target)):
        if not 0.0 <= v <= 1.0:
            raise ValueError(f"{name} = {v} is not a fraction in [0, 1]")
    if hi < 1.0:
        word, clause = "pessimistic", "lies below 1: pessimistic on average"
    elif lo > 1.0:
        word, clause = "over-confident", "lies above 1: over-confident on average"
    else:
        word, clause = "consistent on average", "contains 1: consistent on average"
    return {"word": word, "on_average": clause, "verdict": "met" if inside >= target else "not met"}


def paired_word(diff_lo, diff_hi) -> str:
    """How a method compares with another from the interval of their paired difference (the
    method minus the other; lower is better, as for an error).

    Parameters
    ----------
    diff_lo, diff_hi : float
        The confidence interval of the paired difference (its unit, e.g. deg).

    Returns
    -------
    str
        "better than" when the whole interval is below 0, "worse than" when it is above 0,
        else "not distinguishable from" (an interval that reaches 0 decides nothing).
    """
    lo, hi = _number("diff_lo", diff_lo), _number("diff_hi", diff_hi)
    if lo > hi:
        raise ValueError(f"diff_lo = {lo} is above diff_hi = {hi}")
    return "better than" if hi < 0.0 else ("worse than" if lo > 0.0 else "not distinguishable from")
