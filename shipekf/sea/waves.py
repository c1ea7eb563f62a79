r"""JONSWAP wave spectra and random wave-elevation synthesis.

Two spectral forms are offered, both one-sided in frequency :math:`f` (Hz), in m^2/Hz.

``"eq37"``, the paper's eq. (37), wind-driven (Hasselmann et al. 1973):

.. math:: S(f) = \alpha g^2 (2\pi)^{-4} f^{-5}
          \exp\!\left[-\tfrac54 (f_p/f)^4\right] \gamma^{r(f)},\qquad
          r(f) = \exp\!\left[-\frac{(f-f_p)^2}{2\sigma^2 f_p^2}\right],

with :math:`\sigma = 0.07` for :math:`f \le f_p` and 0.09 above.  The paper states only
:math:`\gamma = 3.3`; it reports :math:`H_s \approx 5.2` m and :math:`f_p \approx 0.09` Hz at
:math:`U_{10} = 13.8` m/s.  We close the form with Phillips' constant
:math:`\alpha = 0.0081` and the Pierson-Moskowitz fully developed peak
(Stewart 2008, eqs. 16.29-16.33):

.. math:: \omega_p = 0.877\, g / U_{19.5}, \qquad U_{19.5} = 1.026\, U_{10},

which gives :math:`H_s = 5.28` m and :math:`f_p = 0.097` Hz at 13.8 m/s (see the book's
wave-spectrum chapter for the alternatives and why this one was chosen).

``"dnv"``, DNV-RP-C205's normalised form, given :math:`H_s`, :math:`T_p` and :math:`\gamma`:

.. math:: S(f) = A_\gamma \tfrac{5}{16} H_s^2 f_p^4 f^{-5}
          \exp\!\left[-\tfrac54 (f/f_p)^{-4}\right]\gamma^{r(f)}, \qquad
          A_\gamma = 1 - 0.287\ln\gamma .

It integrates to :math:`H_s` only approximately (:math:`A_\gamma` is a fit), whereas eq. (37)'s
:math:`H_s` is whatever its :math:`\alpha` and :math:`\gamma` make it.

The significant wave height is :math:`H_s = 4\sqrt{m_0}` with :math:`m_0 = \int S\,df`.
"""
from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import fft as sfft
from scipy import integrate

from shipekf.core.conventions import G
from shipekf.core.validate import check_choice, check_range
from shipekf.sea.beaufort import BEAUFORT_U10, check_beaufort

PHILLIPS_ALPHA = 0.0081
SPECTRUM_FORMS = ("eq37", "dnv")


@dataclass(frozen=True)
class SeaState:
    """A JONSWAP sea.

    Parameters
    ----------
    u10 : float
        Wind speed at 10 m (m/s), in (0, 60].
    gamma : float
        Peak enhancement factor, in [1, 10]; the paper's 3.3.
    form : {"eq37", "dnv"}
        Spectral form, see the module docstring.
    alpha : float
        Phillips' constant of eq. (37), in (0, 0.1].
    hs, tp : float or None
        For ``form="dnv"`` only (another form with either is a ``ValueError``): significant
        height (m), in (0, 30], and peak period (s), in [0.5, 30].  ``None`` takes them from the
        eq. (37) spectrum at the same ``u10``.
    """

    u10: float = BEAUFORT_U10[6]
    gamma: float = 3.3
    form: str = "eq37"
    alpha: float = PHILLIPS_ALPHA
    hs: float | None = None
    tp: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "u10", check_range("sea.u10", self.u10, 0.0, 60.0, lo_open=True))
        object.__setattr__(self, "gamma", check_range("sea.gamma", self.gamma, 1.0, 10.0))
        check_choice("sea.form", self.form, SPECTRUM_FORMS)
        object.__setattr__(self, "alpha", check_range("sea.alpha", self.alpha, 0.0, 0.1, lo_open=True))
        if self.hs is not None:
            object.__setattr__(self, "hs", check_range("sea.hs", self.hs, 0.0, 30.0, lo_open=True))
        if self.tp is not None:
            object.__setattr__(self, "tp", check_range("sea.tp", self.tp, 0.5, 30.0))
        if self.form != "dnv" and (self.hs is not None or self.tp is not None):
            given = "sea.hs" if self.hs is not None else "sea.tp"
            raise ValueError(f"{given} = {self.hs if self.hs is not None else self.tp!r} is used by "
                             f"sea.form = 'dnv' only; with sea.form = {self.form!r} the wind u10 sets the "
                             f"sea: give form = 'dnv' as well, or leave hs and tp out")

    def at_beaufort(self, n) -> "SeaState":
        """This sea at Beaufort ``n`` (0-12, :func:`shipekf.sea.beaufort.check_beaufort`).

        Only the wind changes: ``u10`` becomes the top of the WMO band, and the spectral form,
        ``gamma`` and ``alpha`` stay.  A DNV sea's explicit ``hs`` and ``tp`` are dropped (set
        to ``None``), because the Beaufort number sets them through ``u10``.
        """
        return replace(self, u10=BEAUFORT_U10[check_beaufort(n)], hs=None, tp=None)

    @property
    def fp(self) -> float:
        """Peak frequency (Hz)."""
        if self.form == "dnv" and self.tp is not None:
            return 1.0 / self.tp
        return pm_peak_frequency(self.u10)

    @property
    def Tp(self) -> float:
        """Peak period (s)."""
        return 1.0 / self.fp

    @property
    def Hs(self) -> float:
        """Significant wave height 4 sqrt(m0) of this spectrum (m)."""
        return 4.0 * math.sqrt(spectral_moment(self, 0))

    def replace(self, **changes) -> "SeaState":
        return replace(self, **changes)


def pm_peak_frequency(u10: float) -> float:
    """Pierson-Moskowitz peak frequency (Hz): omega_p = 0.877 g / U19.5, U19.5 = 1.026 U10."""
    return 0.877 * G / (1.026 * u10) / (2.0 * math.pi)


def _peak_shape(f: np.ndarray, fp: float, gamma: float) -> np.ndarray:
    sigma = np.where(f <= fp, 0.07, 0.09)
    return gamma ** np.exp(-((f - fp) ** 2) / (2.0 * sigma**2 * fp**2))


def jonswap_eq37(f, u10: float, gamma: float = 3.3, alpha: float = PHILLIPS_ALPHA,
                 fp: float | None = None) -> np.ndarray:
    """The paper's eq. (37), S(f) in m^2/Hz for f in Hz (0 where f <= 0).

    ``fp`` defaults to :func:`pm_peak_frequency` of ``u10``.
    """
    f = np.asarray(f, dtype=float)
    fp = pm_peak_frequency(u10) if fp is None else fp
    out = np.zeros_like(f)
    pos = f > 0
    fpos = f[pos]
    out[pos] = (alpha * G**2 * (2 * np.pi) ** -4 * fpos**-5
                * np.exp(-1.25 * (fp / fpos) ** 4) * _peak_shape(fpos, fp, gamma))
    return out


def jonswap_dnv(f, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """DNV-RP-C205 JONSWAP, S(f) in m^2/Hz for f in Hz, given Hs (m), Tp (s) and gamma."""
    f = np.asarray(f, dtype=float)
    fp = 1.0 / tp
    out = np.zeros_like(f)
    pos = f > 0
    fpos = f[pos]
    a_gamma = 1.0 - 0.287 * math.log(gamma)
    out[pos] = (a_gamma * 5.0 / 16.0 * hs**2 * fp**4 * fpos**-5
                * np.exp(-1.25 * (fpos / fp) ** -4) * _peak_shape(fpos, fp, gamma))
    return out


def spectrum(sea: SeaState, f) -> np.ndarray:
    """Wave spectrum S(f) of ``sea`` in m^2/Hz at frequencies ``f`` (Hz), any shape."""
    if sea.form == "eq37":
        return jonswap_eq37(f, sea.u10, sea.gamma, sea.alpha)
    hs, tp = dnv_parameters(sea)
    return jonswap_dnv(f, hs, tp, sea.gamma)


@functools.lru_cache(maxsize=256)
def dnv_parameters(sea: SeaState) -> tuple[float, float]:
    """(Hs, Tp) used by the DNV form: the given ones, else those of eq. (37) at ``u10``."""
    base = replace(sea, form="eq37", hs=None, tp=None)
    return (base.Hs if sea.hs is None else sea.hs, base.Tp if sea.tp is None else sea.tp)


def encounter_frequency(f, speed: float, heading_deg: float) -> np.ndarray:
    r"""Encounter frequency (Hz) of deep-water waves of frequency ``f`` (Hz) seen from a ship at
    ``speed`` (m/s) whose heading relative to the waves is ``heading_deg`` (180 = head seas):
    :math:`\omega_e = \omega - \omega^2 U\cos\beta/g`, shape of ``f``."""
    w = 2.0 * np.pi * np.asarray(f, dtype=float)
    return (w - w**2 * speed * math.cos(math.radians(heading_deg)) / G) / (2.0 * np.pi)


def spectral_moment(sea: SeaState, n: int = 0) -> float:
    """Spectral moment m_n = integral of f^n S(f) df (m^2 Hz^n), by adaptive quadrature."""
    fp = sea.fp
    fn = lambda f: f**n * float(spectrum(sea, np.array([f]))[0])  # noqa: E731
    pieces = [(fp * 0.2, fp), (fp, fp * 3.0), (fp * 3.0, fp * 50.0)]
    return float(sum(integrate.quad(fn, a, b, limit=200)[0] for a, b in pieces))


@dataclass(frozen=True)
class WaveComponents:
    """A random realisation of a sea as a sum of harmonic components.

    ``eta(t) = sum_k amp[k] * cos(2 pi f[k] t + phase[k])`` at the centre of rotation.

    Attributes
    ----------
    f : ndarray, shape (K,)
        Component frequencies (Hz), uniformly spaced by ``df`` starting at ``df``.
    amp : ndarray, shape (K,)
        Amplitudes sqrt(2 S(f) df) (m).
    phase : ndarray, shape (K,)
        Random phases, uniform in [0, 2 pi) (rad).
    period : float
        The record repeats after ``period = 1/df`` seconds, never earlier.
    """

    f: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    period: float = field(default=0.0)

    @property
    def df(self) -> float:
        return float(self.f[1] - self.f[0]) if self.f.size > 1 else 1.0 / self.period


MIN_PERIOD_S = 600.0
"""Shortest repeat period of a synthesised record (s); it fixes the frequency resolution."""


def fft_length(n_samples: int, fs: float) -> int:
    """Even FFT length >= both the record and ``MIN_PERIOD_S`` seconds at ``fs``."""
    m = max(int(n_samples), int(math.ceil(MIN_PERIOD_S * fs)))
    m = sfft.next_fast_len(m, real=True)
    return m + (m % 2)


def wave_components(sea: SeaState, n_samples: int, fs: float,
                    rng: np.random.Generator) -> WaveComponents:
    """Draw the random phases of a sea for a record of ``n_samples`` at ``fs`` Hz.

    The frequency grid is that of an inverse FFT of length :func:`fft_length`, so the record
    does not repeat within its duration; amplitudes are deterministic, sqrt(2 S df), and the
    phases come from ``rng`` (uniform in [0, 2 pi)).  Components up to the Nyquist frequency
    (exclusive) are kept.
    """
    m = fft_length(n_samples, fs)
    period = m / fs
    k = np.arange(1, m // 2)
    f = k / period
    amp = np.sqrt(2.0 * spectrum(sea, f) / period)
    phase = rng.uniform(0.0, 2.0 * np.pi, size=f.size)
    return WaveComponents(f=f, amp=amp, phase=phase, period=period)


DROP_ENERGY = 1e-12
"""Largest fraction of any channel's variance (of every derivative) that the direct sum of
:func:`synthesize` may leave out: its amplitude error is at most about 1e-6 of the standard
deviation, far below any sensor's resolution."""


SUM_BLOCK = 256
"""Samples per block of :func:`synthesize`'s direct sum (at most): its table of exponentials
is ``SUM_BLOCK`` x K.  256 was the fastest of 128-1024 for a 600 s record at 100 Hz (about
3.5 times faster than one table of 2e6 entries)."""


def _significant(c: np.ndarray, w: np.ndarray, derivatives: int, drop: float) -> np.ndarray:
    """Mask of the components needed so that, for every channel and derivative, the left-out
    ones hold at most the fraction ``drop`` of the variance.

    The sum over all components of the FFT grid (up to the Nyquist frequency) is what makes a
    direct sum slow (a 600 s record at 100 Hz has 30 000 of them); the sea and the hull put
    their energy in a few hundred."""
    keep = np.zeros(w.size, dtype=bool)
    for d in range(derivatives + 1):
        e = np.abs(c * (w ** d if d else 1.0)) ** 2             # (C, K) variance per component
        for row in e:
            total = row.sum()
            if total == 0.0:
                continue
            budget = drop * total
            # the rule drops the smallest first while their sum stays within the budget; every
            # value <= budget / K comes before the others and all of them together hold at
            # most the budget, so they are dropped without sorting (most of the grid: about
            # 30 times faster than sorting it all), and only the rest is sorted
            small = row <= budget / row.size
            rest = np.flatnonzero(~small)
            order = rest[np.argsort(row[rest], kind="stable")]  # smallest first, ties by index
            dropped = np.cumsum(row[order]) <= budget - row[small].sum()
            keep[order[~dropped]] = True
    return keep


class _OneBlasThread:
    """A context in which the process's BLAS (OpenBLAS or MKL, what threadpoolctl can limit)
    runs on one thread.  The limit is process-wide, so it is taken by the first of the
    threads that enter and given back by the last that leaves: threads of one process
    (a multi-threaded Dask worker's) synthesizing at once all keep one BLAS thread."""

    def __init__(self):
        self._lock = threading.Lock()
        self._depth = 0
        self._limiter = None
        self._controller = None   # the loaded libraries, looked up once (about 1 ms a time)

    def __enter__(self):
        with self._lock:
            if self._depth == 0:
                if self._controller is None:
                    from threadpoolctl import ThreadpoolController

                    self._controller = ThreadpoolController()
                self._limiter = self._controller.limit(limits=1, user_api="blas")
            self._depth += 1
        return self

    def __exit__(self, *exc):
        with self._lock:
            self._depth -= 1
            if self._depth == 0:
                self._limiter.restore_original_limits()
                self._limiter = None
        return False


_one_blas_thread = _OneBlasThread()


def synthesize(comp: WaveComponents, transfer: np.ndarray, n_samples: int, fs: float,
               freq_e: np.ndarray | None = None, derivatives: int = 0,
               drop_energy: float = DROP_ENERGY) -> np.ndarray:
    """Time series of responses to a wave realisation, and their time derivatives.

    Parameters
    ----------
    comp : WaveComponents
    transfer : ndarray, shape (C, K), complex
        Response per metre of wave amplitude of each of C channels at each component
        (1 for the elevation itself).
    n_samples : int
        Record length; ``t = arange(n_samples) / fs``.
    fs : float
        Sampling rate (Hz).
    freq_e : ndarray, shape (K,), optional
        Encounter frequencies (Hz).  ``None`` (zero speed) means ``comp.f`` and uses the
        inverse FFT; otherwise the components are summed directly.
    derivatives : int
        Also return derivatives up to this order (0-2).
    drop_energy : float
        With ``freq_e``: the direct sum leaves out the weakest components that together hold
        at most this fraction of each channel's (and each derivative's) variance
        (:data:`DROP_ENERGY`); the inverse FFT always uses all of them.

    Returns
    -------
    ndarray, shape (derivatives + 1, C, n_samples)
        ``out[d, c]`` is the d-th time derivative of channel c (unit/s^d).
    """
    transfer = np.atleast_2d(np.asarray(transfer, dtype=complex))
    c = transfer * (comp.amp * np.exp(1j * comp.phase))  # (C, K) complex amplitudes
    out = np.empty((derivatives + 1, transfer.shape[0], n_samples))
    if freq_e is None:
        m = int(round(comp.period * fs))
        w = 2.0 * np.pi * comp.f
        for d in range(derivatives + 1):
            spec = np.zeros((c.shape[0], m // 2 + 1), dtype=complex)
            spec[:, 1:m // 2] = c * (1j * w) ** d * (m / 2.0)
            out[d] = sfft.irfft(spec, n=m, axis=-1)[:, :n_samples]
        return out
    if n_samples == 0:
        return out
    w = 2.0 * np.pi * np.asarray(freq_e, dtype=float)
    keep = _significant(c, w, derivatives, drop_energy)
    c, w = c[:, keep], w[keep]
    step = min(n_samples, max(1, min(SUM_BLOCK, 2_000_000 // max(w.size, 1))))
    # exp(i w t) at t = (i0 + j) / fs is exp(i w j / fs) exp(i w i0 / fs): the first factor is
    # one table for every block and the second goes into the block's coefficients, so a
    # block costs K exponentials and one real product, Re(e c) = Re(e) Re(c) - Im(e) Im(c),
    # for all channels and derivatives at once.  A short block keeps the table small (its
    # exponentials were 60 % of the sum's time with 2e6 of them) and in cache
    rot = np.exp(1j * np.outer(np.arange(step) / fs, w))    # (step, K)
    table = rot.view(float)                                  # (step, 2K): Re, Im interleaved
    cd = np.concatenate([(c * (1j * w) ** d).T for d in range(derivatives + 1)], axis=1)  # (K, (d+1) C)
    coef = np.empty((2 * w.size, cd.shape[1]))
    nc = c.shape[0]
    # one BLAS thread: a threaded matrix product splits its sums by the number of threads,
    # and the same seed must give the same bits however many cores the machine lends
    with _one_blas_thread:
        for i0 in range(0, n_samples, step):
            k = min(step, n_samples - i0)
            cb = cd * np.exp(1j * (i0 / fs) * w)[:, None]
            coef[0::2], coef[1::2] = cb.real, -cb.imag
            y = table[:k] @ coef                             # (k, (d+1) C)
            out[:, :, i0:i0 + k] = y.T.reshape(derivatives + 1, nc, k)
    return out
