import math

import numpy as np
import pytest

from shipekf.sea import waves
from shipekf.sea.waves import SeaState


def test_paper_sea_reproduces_reported_hs_and_fp():
    sea = SeaState()  # Beaufort 6, U10 = 13.8 m/s
    assert sea.u10 == 13.8
    assert sea.Hs == pytest.approx(5.2, abs=0.15)   # paper: Hs ~ 5.2 m
    assert sea.fp == pytest.approx(0.09, abs=0.01)  # paper: fp ~ 0.09 Hz


def test_hs_is_four_sqrt_m0_and_matches_trapezoid():
    sea = SeaState()
    f = np.linspace(1e-3, 5.0, 200001)
    m0 = np.trapezoid(waves.spectrum(sea, f), f)
    assert sea.Hs == pytest.approx(4 * math.sqrt(m0), rel=1e-4)


def test_spectrum_peaks_at_fp():
    for u in (5.0, 13.8, 25.0):
        sea = SeaState(u10=u)
        f = np.linspace(sea.fp * 0.3, sea.fp * 3, 30001)
        assert f[np.argmax(waves.spectrum(sea, f))] == pytest.approx(sea.fp, rel=1e-3)


def test_spectrum_zero_at_nonpositive_frequency():
    assert np.all(waves.spectrum(SeaState(), np.array([-1.0, 0.0])) == 0.0)


def test_hs_grows_with_beaufort():
    hs = [SeaState().at_beaufort(n).Hs for n in range(13)]
    assert all(b > a for a, b in zip(hs, hs[1:]))


def test_dnv_form_integrates_close_to_its_hs():
    sea = SeaState(form="dnv", hs=4.0, tp=10.0, gamma=3.3)
    assert sea.Hs == pytest.approx(4.0, rel=0.03)
    assert sea.fp == pytest.approx(0.1)


def test_dnv_form_defaults_to_eq37_hs_tp():
    eq37, dnv = SeaState(), SeaState(form="dnv")
    assert dnv.fp == eq37.fp
    assert dnv.Hs == pytest.approx(eq37.Hs, rel=0.03)


def test_long_record_std_matches_spectrum():
    sea = SeaState()
    fs, n = 10.0, 36000  # one hour
    comp = waves.wave_components(sea, n, fs, np.random.default_rng(3))
    eta = waves.synthesize(comp, np.ones((1, comp.f.size)), n, fs)[0, 0]
    assert 4 * eta.std() == pytest.approx(sea.Hs, rel=0.02)


def test_record_does_not_repeat_within_duration():
    sea = SeaState()
    fs, n = 50.0, 4500
    comp = waves.wave_components(sea, n, fs, np.random.default_rng(0))
    assert comp.period >= n / fs
    eta = waves.synthesize(comp, np.ones((1, comp.f.size)), n, fs)[0, 0]
    # no shifted copy of the first 20 s appears later in the record
    head = eta[:1000]
    for lag in range(250, n - 1000, 50):
        assert np.abs(eta[lag:lag + 1000] - head).max() > 0.1


def test_ifft_and_direct_sum_agree_with_derivatives():
    sea = SeaState()
    fs, n = 20.0, 400
    comp = waves.wave_components(sea, n, fs, np.random.default_rng(1))
    H = np.vstack([np.ones(comp.f.size), 0.5j * np.ones(comp.f.size)])
    a = waves.synthesize(comp, H, n, fs, derivatives=2)
    b = waves.synthesize(comp, H, n, fs, freq_e=comp.f, derivatives=2, drop_energy=0.0)
    np.testing.assert_allclose(a, b, atol=1e-9 * np.abs(a).max())
    # the default leaves out at most DROP_ENERGY of each variance: error ~ sqrt of it
    c = waves.synthesize(comp, H, n, fs, freq_e=comp.f, derivatives=2)
    for d in range(3):
        for ch in range(2):
            err = np.sqrt(np.mean((c[d, ch] - a[d, ch]) ** 2))
            assert err <= 2.0 * math.sqrt(waves.DROP_ENERGY) * a[d, ch].std()
    # the derivative agrees with finite differences of a band-limited series
    low = waves.synthesize(comp, (comp.f < 0.5).astype(float), n, fs, derivatives=1)
    d_fd = np.gradient(low[0, 0], 1 / fs)
    np.testing.assert_allclose(d_fd[5:-5], low[1, 0, 5:-5], atol=0.01 * np.abs(low[1, 0]).max())


def _significant_by_full_sort(c, w, derivatives, drop):
    """The rule of waves._significant, by sorting every component (the plain reference)."""
    keep = np.zeros(w.size, dtype=bool)
    for d in range(derivatives + 1):
        for row in np.abs(c * (w ** d if d else 1.0)) ** 2:
            if row.sum() == 0.0:
                continue
            order = np.argsort(row, kind="stable")
            keep[order[~(np.cumsum(row[order]) <= drop * row.sum())]] = True
    return keep


@pytest.mark.parametrize("drop", [0.0, 1e-12, 1e-6, 0.1])
def test_significant_components_are_those_of_the_full_sort(drop):
    """The shortcut (values <= budget / K dropped unsorted) keeps exactly the components the
    smallest-first rule keeps, on spectra spanning 300 orders of magnitude, with exact zeros,
    an all-zero channel and ties."""
    rng = np.random.default_rng(7)
    k = 5000
    w = np.linspace(0.01, 30.0, k)
    c = (rng.normal(size=(4, k)) + 1j * rng.normal(size=(4, k))) * 10.0 ** rng.uniform(-150, 0, size=(4, k))
    c[1, ::3] = 0.0
    c[2] = 0.0
    c[3, 100:200] = 1e-9
    for derivatives in (0, 2):
        got = waves._significant(c, w, derivatives, drop)
        assert np.array_equal(got, _significant_by_full_sort(c, w, derivatives, drop))
    e = np.abs(c[0]) ** 2
    kept = waves._significant(c[:1], w, 0, drop)
    assert e[~kept].sum() <= drop * e.sum()


def test_direct_sum_is_the_same_in_blocks_of_any_length(monkeypatch):
    """The block length of the direct sum (SUM_BLOCK) changes only the rounding."""
    sea = SeaState()
    fs, n = 10.0, 1000
    comp = waves.wave_components(sea, n, fs, np.random.default_rng(2))
    H = np.vstack([np.ones(comp.f.size), 0.3 - 0.2j * np.ones(comp.f.size)])
    f_e = comp.f * 1.1
    ref = waves.synthesize(comp, H, n, fs, freq_e=f_e, derivatives=2)
    for block in (1, 7, 1000, 5000):
        monkeypatch.setattr(waves, "SUM_BLOCK", block)
        np.testing.assert_allclose(waves.synthesize(comp, H, n, fs, freq_e=f_e, derivatives=2), ref,
                                   rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("kw, field", [
    ({"u10": -1.0}, "sea.u10"), ({"u10": 0.0}, "sea.u10"), ({"u10": float("nan")}, "sea.u10"),
    ({"gamma": 0.5}, "sea.gamma"), ({"form": "pm"}, "sea.form"), ({"alpha": 0.0}, "sea.alpha"),
    ({"hs": -2.0}, "sea.hs"), ({"tp": 0.0}, "sea.tp"), ({"u10": "fast"}, "sea.u10"),
])
def test_bad_sea_values(kw, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        SeaState(**kw)


@pytest.mark.parametrize("n", [-1, 13, 6.5, "6", True])
def test_bad_beaufort(n):
    with pytest.raises(ValueError, match="beaufort"):
        SeaState().at_beaufort(n)


def test_hs_and_tp_need_the_dnv_form():
    with pytest.raises(ValueError, match=r"sea\.hs = 2\.0 is used by sea\.form = 'dnv' only"):
        SeaState(hs=2.0, tp=15.0)
    with pytest.raises(ValueError, match=r"sea\.tp = 15\.0 is used by sea\.form = 'dnv' only"):
        SeaState(tp=15.0)
    sea = SeaState(form="dnv", hs=2.0, tp=15.0)
    assert sea.fp == pytest.approx(1 / 15.0) and sea.Hs == pytest.approx(2.0, rel=0.02)


def test_the_one_blas_thread_limit_holds_while_any_thread_is_inside():
    """The direct sum's BLAS limit is process-wide: with two threads inside at once, the first
    to leave must not give the limit back while the other still multiplies; the last restores it."""
    import threading

    from threadpoolctl import threadpool_info

    from shipekf.sea.waves import _one_blas_thread

    def blas():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    before = blas()
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()
    seen = {}

    def first():
        with _one_blas_thread:
            a_in.set()
            b_in.wait(10)
        a_out.set()

    def second():
        a_in.wait(10)
        with _one_blas_thread:
            b_in.set()
            a_out.wait(10)
            seen["inside"] = blas()

    threads = [threading.Thread(target=f) for f in (first, second)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(20)
    assert seen["inside"] and set(seen["inside"]) == {1}
    assert blas() == before
