"""Figures of the book: the only module of :mod:`shipekf` that imports matplotlib.

Every function takes simulation results in SI units (rad, rad/s, m/s^2), converts to degrees
only for display, and returns a :class:`matplotlib.figure.Figure` made with
:func:`matplotlib.pyplot.subplots` at a fixed size and resolution.  Call :func:`set_style`
once (``shipekf.book.notebook.setup`` does) for the book's look.  Nothing here draws random
numbers or reads the clock, so a figure depends only on its inputs.
"""
from __future__ import annotations

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np

from shipekf.core.conventions import wrap_angle
from shipekf.sea import ship as shipmod
from shipekf.sea import waves
from shipekf.study.metrics import error_psd, group_mean_ci, psd_fit_db

DPI = 110
WIDTH = 7.5  # inches: the text width of the book's theme at DPI
COLORS = {"truth": "#1f4e79", "measured": "#d1495b", "model": "#1f4e79", "alt": "#edae49",
          "data": "#00798c", "long": "#8a8a8a", "band1": "#d1495b", "band2": "#30638e",
          "heave": "#66a182"}

_STYLE = {
    "figure.dpi": DPI,
    "savefig.dpi": DPI,
    "figure.figsize": (WIDTH, 4.0),
    "font.size": 9.5,
    "axes.titlesize": 10,
    "axes.labelsize": 9.5,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.2,
    "legend.frameon": False,
    "axes.prop_cycle": mpl.cycler(color=["#1f4e79", "#d1495b", "#edae49", "#00798c", "#66a182"]),
    "svg.hashsalt": "shipekf",
}


ESTIMATOR_COLORS = {"EKF": "#2a9134", "EKF, adaptive R": "#7b3294", "MEKF": "#0072b2", "CF": "#d1495b",
                    "accelerometer": "#edae49", "VQF": "#00798c", "Madgwick": "#e7298a",
                    "Mahony": "#8c564b", "MEKF + GNSS": "#56b4e9", "smsfusion VRU": "#a6761d",
                    "smsfusion AidedINS": "#e6ab02"}
"""One colour per estimator in every chapter (the paper draws the EKF green)."""
ESTIMATOR_ALIASES = {"ekf": "EKF", "ekf estimate": "EKF", "cf": "CF", "complementary filter": "CF",
                     "accel": "accelerometer", "acc": "accelerometer", "accelerometer tilt": "accelerometer",
                     "vqf": "VQF", "madgwick": "Madgwick", "mahony": "Mahony",
                     "ekf, adaptive r": "EKF, adaptive R", "mekf": "MEKF"}
"""Other labels the chapters use for the estimators of :data:`ESTIMATOR_COLORS`."""
_EXTRA_COLORS = ("#8a8a8a", "#b15928", "#6a3d9a", "#1b9e77")


__all__ = ["DPI", "WIDTH", "COLORS", "ESTIMATOR_COLORS", "ESTIMATOR_ALIASES", "EKF_COLOR", "SEA_ESTIMATORS", "estimator_color", "set_style", "wave_figure", "motion_figure", "rao_figure", "rao_table_figure", "roll_damping_figure", "rates_figure", "tilt_figure", "bias_figure", "angle_estimate_figure", "yaw_figure", "cf_tuning_figure", "error_psd_figure", "close_all", "sea_state_rmse_figure", "consistency_figure", "tuning_sea_figure", "recorded_estimate_figure", "peer_error_figure", "grouped_bar_figure", "inclination_figure", "tilt_nees_figure", "heave_filter_figure", "heave_series_figure", "heave_error_psd_figure", "manoeuvre_figure"]


def estimator_color(label: str, k: int = 0) -> str:
    """The colour of estimator ``label`` (:data:`ESTIMATOR_COLORS`, case-insensitive, with
    :data:`ESTIMATOR_ALIASES`).  A label not listed but naming a setting of a listed estimator
    ("VQF, rest detection off") gets that estimator's colour; any other label gets the
    ``k``-th of a few spare colours."""
    for name in (str(label), str(label).split(",")[0]):
        name = ESTIMATOR_ALIASES.get(name.strip().lower(), name.strip())
        if name in ESTIMATOR_COLORS:
            return ESTIMATOR_COLORS[name]
    return _EXTRA_COLORS[k % len(_EXTRA_COLORS)]


EKF_COLOR = ESTIMATOR_COLORS["EKF"]
"""Colour of EKF estimates."""


def _plain_log_ticks(axis, minor: bool = False) -> None:
    """Label a logarithmic axis with plain numbers (0.1, 1, 10), and with ``minor`` also its
    2 and 5 minor ticks (and 3)."""
    axis.set_major_formatter(mpl.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    if minor:
        axis.set_minor_formatter(mpl.ticker.FuncFormatter(
            lambda v, _: f"{v:g}" if round(v / 10 ** np.floor(np.log10(v)), 6) in (2.0, 3.0, 5.0) else ""))


def set_style() -> None:
    """Apply the book's matplotlib style (rcParams) and NumPy print options."""
    mpl.rcParams.update(_STYLE)
    np.set_printoptions(precision=4, suppress=True)


def _subplots(nrows: int, ncols: int = 1, height: float = 4.0, **kw):
    return plt.subplots(nrows, ncols, figsize=(WIDTH, height), dpi=DPI, **kw)


def wave_figure(sim, sea=None, long_sim=None, dnv_gamma: float | None = None,
                fmax: float = 0.4):
    """The paper's Figure 2: wave elevation record and its JONSWAP spectrum.

    Parameters
    ----------
    sim : shipekf.Simulation
        Supplies the record ``eta`` (m) and its sampling rate.
    sea : shipekf.SeaState, optional
        The sea whose spectrum is drawn (default: the simulation's).
    long_sim : shipekf.Simulation, optional
        A longer record of the same sea; its Welch estimate is drawn too.
    dnv_gamma : float, optional
        Peak factor of the overlaid DNV-RP-C205 form (default: ``sea.gamma``); the DNV form
        takes the eq. (37) spectrum's Hs and Tp.
    fmax : float
        Upper frequency limit of the spectrum panel (Hz).
    """
    sea = sim.scenario.sea if sea is None else sea
    fs = sim.scenario.fs
    fig, (ax1, ax2) = _subplots(2, 1, height=5.6, gridspec_kw={"height_ratios": [1, 1.25]})
    hs, fp = sea.Hs, sea.fp

    ax1.plot(sim.t, sim.eta, color=COLORS["model"], lw=1.0)
    for s in (-1, 1):
        ax1.axhline(s * hs / 2, color=COLORS["band1"], ls="--", lw=0.9)
    ax1.text(sim.t[-1], hs / 2, r"$\pm H_s/2$", color=COLORS["band1"], ha="right", va="bottom",
             fontsize=8.5)
    ax1.set_xlim(sim.t[0], sim.t[-1])
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel(r"elevation $\eta$ (m)")
    ax1.set_title(f"Wave elevation, U10 = {sea.u10:.1f} m/s "
                  f"(record: 4 std = {4 * np.std(sim.eta):.2f} m)")

    f = np.linspace(0.0, fmax, 2001)
    S = waves.spectrum(sea, f)
    ax2.plot(f, S, color=COLORS["model"], lw=1.8,
             label=f"{'eq. (37)' if sea.form == 'eq37' else 'DNV'}, $\\gamma$ = {sea.gamma:g}")
    hs_d, tp_d = waves.dnv_parameters(sea.replace(form="dnv"))
    g_d = sea.gamma if dnv_gamma is None else dnv_gamma
    ax2.plot(f, waves.jonswap_dnv(f, hs_d, tp_d, g_d), color=COLORS["alt"], ls="--", lw=1.4,
             label=f"DNV-RP-C205, same $H_s$, $T_p$; $\\gamma$ = {g_d:.2f}")
    fw, Pw = error_psd(sim.eta, fs, nperseg=max(16, sim.eta.size // 2))   # three half-record segments
    keep = fw <= fmax
    ax2.plot(fw[keep], Pw[keep], color=COLORS["data"], marker="o", ms=3.5, lw=1.0,
             label=f"Welch, this {sim.t[-1] - sim.t[0] + 1 / fs:.0f} s record")
    if long_sim is not None:
        fl, Pl = error_psd(long_sim.eta, long_sim.scenario.fs,
                           nperseg=min(long_sim.eta.size, int(round(200.0 * long_sim.scenario.fs))))
        keep = fl <= fmax
        dur = long_sim.t[-1] - long_sim.t[0] + 1 / long_sim.scenario.fs
        ax2.plot(fl[keep], Pl[keep], color=COLORS["long"], lw=1.0,
                 label=f"Welch, a {dur / 60:.0f} min record")
    ax2.axvline(fp, color=COLORS["band1"], ls=":", lw=1.0)
    smax = float(S.max())
    ax2.annotate(f"$f_p$ = {fp:.3f} Hz ($T_p$ = {1 / fp:.1f} s)\n$H_s = 4\\sqrt{{m_0}}$ = {hs:.2f} m",
                 xy=(fp, smax), xytext=(fp + 0.06, 0.8 * smax), fontsize=8.5,
                 arrowprops={"arrowstyle": "->", "lw": 0.8, "color": "0.3"})
    ax2.set_xlim(0.0, fmax)
    ax2.set_ylim(0.0, 1.25 * max(smax, float(Pw[fw <= fmax].max())))
    ax2.set_xlabel("frequency f (Hz)")
    ax2.set_ylabel(r"S(f) (m$^2$/Hz)")
    ax2.set_title("JONSWAP spectrum")
    ax2.legend(loc="upper right", bbox_to_anchor=(1.0, 0.62))
    fig.tight_layout()
    return fig


def _angle_panels(axes, t, angles_deg, text_amp, fig3_amp, color, label):
    names = ("roll", "pitch", "yaw")
    for i, ax in enumerate(axes):
        ax.plot(t, angles_deg[:, i], color=color, lw=1.0, label=label)
        if text_amp is not None:
            a = text_amp[i]
            ax.axhspan(-a, a, color=COLORS["band1"], alpha=0.07, lw=0)
            for s in (-1, 1):
                ax.axhline(s * a, color=COLORS["band1"], ls="--", lw=0.9)
        if fig3_amp is not None:
            for s in (-1, 1):
                ax.axhline(s * fig3_amp[i], color=COLORS["band2"], ls=":", lw=1.1)
        lim = max(np.abs(angles_deg[:, i]).max(), text_amp[i] if text_amp is not None else 0.0)
        ax.set_ylim(-1.25 * lim, 1.25 * lim)
        sym = (r"$\phi$", r"$\theta$", r"$\psi-\bar\psi$")[i]
        ax.set_ylabel(f"{names[i]} {sym} (deg)")
    axes[-1].set_xlabel("time (s)")
    axes[0].set_xlim(t[0], t[-1])


def _slash(values) -> str:
    return "/".join(f"{v:g}" for v in values)


def motion_figure(sim, text_amplitudes_deg=shipmod.PAPER_AMPLITUDES_DEG,
                  figure3_amplitudes_deg=shipmod.FIGURE3_AMPLITUDES_DEG, label: str | None = None):
    """The paper's Figure 3: roll, pitch and yaw (deg) against time, three panels.

    The shaded band with dashed edges is +- the text's amplitudes (8/5/2 deg), the dotted lines
    +- the amplitudes read off the paper's Figure 3 (5/2/1 deg).  Yaw is drawn about its mean
    ``ship.mean_yaw_deg``.  ``label`` names the curve (default: the ship model).
    """
    fig, axes = _subplots(3, 1, height=5.8, sharex=True)
    ang = np.degrees(sim.euler)
    ang[:, 2] -= sim.scenario.ship.mean_yaw_deg
    if label is None:
        label = "simulated, " + ("eq. (38)" if sim.scenario.ship.model == "eq38" else "RAO model")
    _angle_panels(axes, sim.t, ang, text_amplitudes_deg, figure3_amplitudes_deg,
                  COLORS["truth"], label)
    handles = [mpl.lines.Line2D([], [], color=COLORS["truth"], lw=1.0, label=label)]
    if text_amplitudes_deg is not None:
        handles.append(mpl.lines.Line2D([], [], color=COLORS["band1"], ls="--", lw=0.9,
                                        label=f"± text amplitudes ({_slash(text_amplitudes_deg)} deg)"))
    if figure3_amplitudes_deg is not None:
        handles.append(mpl.lines.Line2D([], [], color=COLORS["band2"], ls=":", lw=1.1,
                                        label=f"± Figure 3 amplitudes ({_slash(figure3_amplitudes_deg)} deg)"))
    axes[0].legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3,
                   borderaxespad=0.2)
    fig.tight_layout()
    return fig


def rao_figure(ship, sea, speed: float = 5.0, headings_deg=(0.0, 45.0, 90.0, 135.0, 180.0),
               fmax: float = 0.4):
    """RAO magnitudes over the wave spectrum (left) and the encounter frequency (right).

    Parameters
    ----------
    ship : shipekf.ShipResponse
        Drawn at its own speed and heading; roll and pitch in deg per metre of wave
        amplitude, heave in m/m.
    sea : shipekf.SeaState
        The spectrum drawn behind the RAOs.
    speed : float
        Ship speed (m/s) of the encounter-frequency panel.
    headings_deg : sequence of float
        Wave headings of the encounter-frequency panel (deg; 180 = head seas).
    """
    fig, (ax1, ax2) = _subplots(1, 2, height=3.6, gridspec_kw={"width_ratios": [1.5, 1]})
    f = np.linspace(1e-4, fmax, 2001)
    H = shipmod.transfer(ship, f)
    ax1.plot(f, np.degrees(np.abs(H[0])), color=COLORS["truth"], label="|roll| (deg/m)")
    ax1.plot(f, np.degrees(np.abs(H[1])), color=COLORS["measured"], label="|pitch| (deg/m)")
    ax1.plot(f, np.abs(H[5]), color=COLORS["heave"], label="|heave| (m/m)")
    ax1.set_xlabel("wave frequency f (Hz)")
    ax1.set_ylabel("|H(f)|")
    ax1.set_xlim(0.0, fmax)
    ax1.set_ylim(bottom=0.0)
    ax1.set_title(f"RAOs at U = {ship.speed:g} m/s, heading {ship.heading_deg:g} deg")
    axs = ax1.twinx()
    axs.fill_between(f, waves.spectrum(sea, f), color=COLORS["long"], alpha=0.25, lw=0,
                     label="S(f)")
    axs.set_ylim(bottom=0.0)
    axs.set_ylabel(r"S(f) (m$^2$/Hz)", color="0.4")
    axs.grid(False)
    axs.spines["right"].set_visible(True)
    ax1.set_zorder(axs.get_zorder() + 1)
    ax1.patch.set_visible(False)
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = axs.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, loc="upper right")

    for i, b in enumerate(headings_deg):
        fe = shipmod.encounter_frequency(f, speed, b)
        ax2.plot(f, fe, lw=1.1, color=plt.cm.viridis(i / max(1, len(headings_deg) - 1)),
                 label=f"{b:g} deg")
    ax2.axvline(sea.fp, color=COLORS["band1"], ls=":", lw=1.0)
    ax2.set_xlim(0.0, fmax)
    ax2.set_xlabel("wave frequency f (Hz)")
    ax2.set_ylabel(r"encounter frequency $f_e$ (Hz)")
    ax2.set_title(f"encounter frequency, U = {speed:g} m/s")
    ax2.legend(title="heading", loc="upper left", fontsize=7.5, title_fontsize=7.5)
    fig.tight_layout()
    return fig


def rao_table_figure(table, headings_deg=(90.0, 135.0, 180.0), parametric=None, eq38_gains=None,
                     period_max: float = 30.0):
    """A seakeeping code's RAOs against the wave period: amplitude (top) and phase (bottom) of
    heave, roll and pitch, one curve per heading.

    Parameters
    ----------
    table : shipekf.RaoTable
        At zero speed.
    headings_deg : sequence of float
        Wave headings drawn (deg; the book's beta, 180 = head seas).
    parametric : shipekf.ShipResponse, optional
        A ``model="rao"`` ship drawn dashed at its own heading for comparison (zero speed).
    eq38_gains : (float, float, float), optional
        The paper's eq. (38) gains (roll, pitch, yaw; rad/m), drawn as dotted horizontal
        lines on the roll and pitch amplitudes (eq. (38) has no heave and no phase).
    period_max : float
        Longest period drawn (s).

    Notes
    -----
    Roll and pitch in deg per metre of wave amplitude, heave in m/m; phases in deg, relative
    to the incident wave at the origin, from the table as
    :func:`shipekf.sea.rao_table.table_transfer` gives it.
    """
    from shipekf.sea.rao_table import table_transfer

    fig, axes = _subplots(2, 3, height=5.2, sharex=True)
    T = np.linspace(max(2.0, float(table.period[0])), period_max, 600)
    f = 1.0 / T
    rows = ((5, "heave", "m/m", 1.0), (0, "roll", "deg/m", np.degrees(1.0)), (1, "pitch", "deg/m", np.degrees(1.0)))
    colors = [plt.cm.viridis(i / max(1, len(headings_deg) - 1) * 0.85) for i in range(len(headings_deg))]
    for b, c in zip(headings_deg, colors):
        H = table_transfer(table, f, b)
        for col, (r, name, unit, scale) in enumerate(rows):
            axes[0, col].plot(T, scale * np.abs(H[r]), color=c, lw=1.2, label=f"table, {b:g} deg")
            ph = np.degrees(np.angle(H[r]))
            ph[np.abs(H[r]) < 1e-9] = np.nan
            axes[1, col].plot(T, ph, color=c, lw=1.0)
    if parametric is not None:
        Hp = shipmod.transfer(parametric.replace(speed=0.0), f)
        for col, (r, name, unit, scale) in enumerate(rows):
            axes[0, col].plot(T, scale * np.abs(Hp[r]), color="0.3", lw=1.0, ls="--",
                              label=f"parametric model, {parametric.heading_deg:g} deg")
            axes[1, col].plot(T, np.degrees(np.angle(Hp[r])), color="0.3", lw=0.9, ls="--")
    if eq38_gains is not None:
        for col, gi in ((1, 0), (2, 1)):
            axes[0, col].axhline(np.degrees(eq38_gains[gi]), color=COLORS["measured"], ls=":", lw=1.1,
                                 label="eq. (38) gain")
    for col, (r, name, unit, scale) in enumerate(rows):
        axes[0, col].set_title(name)
        axes[0, col].set_ylabel(f"|RAO| ({unit})")
        axes[0, col].set_ylim(bottom=0.0)
        axes[1, col].set_ylabel("phase (deg)")
        axes[1, col].set_ylim(-180.0, 180.0)
        axes[1, col].set_yticks([-180, -90, 0, 90, 180])
        axes[1, col].set_xlabel("wave period (s)")
    handles, labels = [], []
    for ax in axes[0]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7.5, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def roll_damping_figure(ships: dict, period_max: float = 25.0, resonance_period: float | None = None):
    """A table hull's roll RAO at several roll dampings: amplitude (left) and phase (right).

    Parameters
    ----------
    ships : dict
        Label (str) to a ``model="table"`` :class:`shipekf.ShipResponse` (its own heading,
        drawn at zero speed), one curve each.
    period_max : float
        Longest period drawn (s).
    resonance_period : float, optional
        The uncoupled roll resonance (s), drawn as a thin vertical line.

    Notes
    -----
    Roll in deg per metre of wave amplitude against the wave period, from
    :func:`shipekf.sea.ship.transfer` (which applies ``rao_roll_zeta``).
    """
    fig, axes = _subplots(1, 2, height=3.4)
    first = next(iter(ships.values()))
    table = shipmod.load_rao_table(first.rao_file, first.rao_ulen)
    T = np.linspace(max(2.0, float(table.period[0])), period_max, 1500)
    styles = ["-", "--", ":", "-."]
    for n, (label, ship) in enumerate(ships.items()):
        H = shipmod.transfer(ship.replace(speed=0.0), 1.0 / T)[0]
        c = plt.cm.viridis(n / max(1, len(ships) - 1) * 0.85)
        axes[0].plot(T, np.degrees(np.abs(H)), color=c, ls=styles[n % 4], lw=1.3, label=label)
        axes[1].plot(T, np.degrees(np.angle(H)), color=c, ls=styles[n % 4], lw=1.1)
    for ax in axes:
        if resonance_period is not None:
            ax.axvline(resonance_period, color="0.6", lw=0.8)
        ax.set_xlabel("wave period (s)")
    axes[0].set_ylabel("|roll RAO| (deg/m)")
    axes[0].set_ylim(bottom=0.0)
    axes[1].set_ylabel("phase (deg)")
    axes[1].set_ylim(-180.0, 180.0)
    axes[1].set_yticks([-180, -90, 0, 90, 180])
    axes[0].legend(fontsize=7.5, frameon=False, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2,
                   borderaxespad=0.2)          # above the axes: the peak fills the top
    fig.tight_layout()
    return fig


def rates_figure(sim):
    """The paper's Figure 4: true and measured body rates p, q, r (deg/s), three rows.

    Left: the rates; right: measured minus true, with the true gyro bias.
    """
    fig, axes = _subplots(3, 2, height=6.0, sharex=True, gridspec_kw={"width_ratios": [1.6, 1]})
    true = np.degrees(sim.omega)
    meas = np.degrees(sim.imu.gyro)
    bias = np.degrees(sim.gyro_bias)
    for i, name in enumerate("pqr"):
        a, b = axes[i]
        a.plot(sim.t, meas[:, i], color=COLORS["measured"], lw=0.8, label="measured (gyro)")
        a.plot(sim.t, true[:, i], color=COLORS["truth"], lw=1.1, label="true")
        a.set_ylabel(f"{name} (deg/s)")
        b.plot(sim.t, meas[:, i] - true[:, i], color=COLORS["measured"], lw=0.5,
               label="measured - true")
        b.plot(sim.t, bias[:, i], color="k", lw=1.3, label="true bias")
        b.set_ylabel(f"error in {name} (deg/s)")
    axes[0, 0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, borderaxespad=0.2)
    axes[0, 1].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, borderaxespad=0.2,
                      fontsize=7.5)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].set_xlim(sim.t[0], sim.t[-1])
    fig.tight_layout()
    return fig


def tilt_figure(sim, force=None, label: str = "accelerometer tilt"):
    """Roll and pitch from the accelerometer against the truth (deg), two rows.

    ``force`` (N, 3) m/s^2 defaults to the simulated accelerometer readings; the tilt is
    :math:`\\phi = \\operatorname{atan2}(f_y, f_z)`,
    :math:`\\theta = \\operatorname{atan2}(-f_x, \\sqrt{f_y^2+f_z^2})`.
    """
    from shipekf.filters.measurements import accel_angles

    tilt = np.degrees(accel_angles(sim.imu.accel if force is None else force))
    true = np.degrees(sim.euler[:, :2])
    fig, axes = _subplots(2, 1, height=4.4, sharex=True)
    for i, name in enumerate(("roll", "pitch")):
        ax = axes[i]
        ax.plot(sim.t, tilt[:, i], color=estimator_color("accelerometer"), lw=0.9, label=label)
        ax.plot(sim.t, true[:, i], color=COLORS["truth"], lw=1.2, label="true")
        ax.set_ylabel(f"{name} (deg)")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=2, borderaxespad=0.2)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_xlim(sim.t[0], sim.t[-1])
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ estimation chapters

def _time_axis(axes, t):
    axes[-1].set_xlabel("time (s)")
    axes[0].set_xlim(t[0], t[-1])


def bias_figure(sim, est, nsigma: float = 1.0, skip_s: float = 2.0):
    """The paper's Figure 5: true gyro bias and the EKF estimate (deg/s), three rows.

    Parameters
    ----------
    sim : shipekf.Simulation
        Supplies the true bias ``gyro_bias`` (N, 3) rad/s.
    est : shipekf.Estimate
        EKF estimate with ``P``; the shaded band is ``nsigma`` posterior standard deviations.
    nsigma : float
        Width of the band in standard deviations.
    skip_s : float
        The y-range is fitted to the curves after ``skip_s`` seconds, so the start-up band
        (P0 = 1 deg/s) does not flatten them; the band is clipped to that range.
    """
    fig, axes = _subplots(3, 1, height=5.8, sharex=True)
    true = np.degrees(sim.gyro_bias)
    b = np.degrees(est.gyro_bias)
    s = nsigma * np.degrees(est.std[:, 3:])
    late = est.t >= est.t[0] + skip_s
    for i, name in enumerate("pqr"):
        ax = axes[i]
        ax.fill_between(est.t, b[:, i] - s[:, i], b[:, i] + s[:, i], color=EKF_COLOR, alpha=0.18,
                        lw=0, label=f"EKF ±{nsigma:g}σ")
        ax.plot(sim.t, true[:, i], color=COLORS["truth"], lw=1.8, label="true bias")
        ax.plot(est.t, b[:, i], color=EKF_COLOR, lw=1.1, label="EKF estimate")
        ax.axhline(0.0, color="0.5", lw=0.6)
        vals = np.concatenate([true[late, i], b[late, i] - s[late, i], b[late, i] + s[late, i], [0.0]])
        lo, hi = vals.min(), vals.max()
        pad = 0.15 * max(hi - lo, 0.02)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_ylabel(f"$b_{name}$ (deg/s)")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, borderaxespad=0.2)
    _time_axis(axes, est.t)
    fig.tight_layout()
    return fig


def angle_estimate_figure(sim, est, acc, axis: int, acc_label: str = "accelerometer",
                          claim_deg: float | None = None, claim_label: str | None = None,
                          zoom_s: float = 6.0):
    """The paper's Figures 6 (roll, ``axis=0``) and 7 (pitch, ``axis=1``).

    Top left: true angle, accelerometer angle and EKF estimate (deg).  Bottom left: the
    errors of the accelerometer angle and of the EKF (deg), with dashed lines at
    ``±claim_deg`` if given.  Right: both over ``zoom_s`` seconds around the largest true
    angle (shaded on the left), where the three curves can be told apart.

    Parameters
    ----------
    sim : shipekf.Simulation
    est : shipekf.Estimate
    acc : array_like, shape (N, 2)
        Accelerometer roll and pitch (rad), e.g. the EKF's (low-passed) measurements.
    axis : {0, 1}
    acc_label : str
        Legend text of the accelerometer curve.
    claim_deg : float, optional
        A claimed error bound to draw in the error panel (deg).
    claim_label : str, optional
        Its legend text.
    zoom_s : float
        Length of the zoomed window (s), > 0.
    """
    name = ("roll", "pitch")[axis]
    sym = (r"$\phi$", r"$\theta$")[axis]
    fig = plt.figure(figsize=(WIDTH, 5.6), dpi=DPI)
    grid = fig.add_gridspec(2, 2, height_ratios=[1.3, 1], width_ratios=[3, 1])
    ax1 = fig.add_subplot(grid[0, 0])
    axz = fig.add_subplot(grid[0, 1])
    ax2 = fig.add_subplot(grid[1, 0], sharex=ax1)
    axz2 = fig.add_subplot(grid[1, 1], sharex=axz)
    true = np.degrees(sim.euler[:, axis])
    a = np.degrees(np.asarray(acc)[:, axis])
    e = np.degrees(est.euler[:, axis])
    k = int(np.argmax(np.abs(true)))
    win = np.abs(sim.t - sim.t[k]) <= zoom_s / 2
    for ax, sel in ((ax1, slice(None)), (axz, win)):
        ax.plot(sim.t[sel], true[sel], color=COLORS["truth"], lw=2.0, label="true")
        ax.plot(sim.t[sel], a[sel], color=estimator_color("accelerometer"), lw=1.0, ls="--", label=acc_label)
        ax.plot(est.t[sel], e[sel], color=EKF_COLOR, lw=1.0, label="EKF")
    for ax in (ax1, ax2):
        ax.axvspan(sim.t[win][0], sim.t[win][-1], color="0.88", lw=0, zorder=0)
    axz.set_title(f"zoom, {zoom_s:g} s (shaded)", fontsize=8)
    axz2.plot(sim.t[win], (a - true)[win], color=estimator_color("accelerometer"), lw=0.8)
    axz2.plot(est.t[win], (e - true)[win], color=EKF_COLOR, lw=1.0)
    axz2.axhline(0.0, color="0.5", lw=0.6)
    axz2.set_xlabel("time (s)")
    for ax in (axz, axz2):
        ax.tick_params(labelsize=7)
    plt.setp(axz.get_xticklabels(), visible=False)
    ax1.set_ylabel(f"{name} {sym} (deg)")
    ax1.legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, borderaxespad=0.2)
    ax2.plot(sim.t, a - true, color=estimator_color("accelerometer"), lw=0.8, label=f"{acc_label} − true")
    ax2.plot(est.t, e - true, color=EKF_COLOR, lw=1.0, label="EKF − true")
    if claim_deg is not None:
        for sgn in (-1, 1):
            ax2.axhline(sgn * claim_deg, color="k", ls=":", lw=1.0,
                        label=claim_label if sgn > 0 else None)
    ax2.axhline(0.0, color="0.5", lw=0.6)
    ax2.set_ylabel(f"error in {name} (deg)")
    ax2.legend(loc="upper right", ncol=3, fontsize=7.5)
    lim = max(np.abs(a - true).max(), np.abs(e - true).max(), claim_deg or 0.0)
    ax2.set_ylim(-1.35 * lim, 1.35 * lim)
    plt.setp(ax1.get_xticklabels(), visible=False)
    _time_axis((ax1, ax2), sim.t)
    fig.tight_layout()
    return fig


def yaw_figure(sim, estimates: dict, nsigma: float = 3.0):
    """Yaw error and yaw-rate-bias error of EKF variants, with their ``±nsigma`` bands.

    One column per estimate (``estimates``: column title -> `Estimate` with ``P``); top row
    the yaw error (deg, wrapped), bottom row the :math:`b_r` error (deg/s).  Each band is the
    filter's own ``nsigma`` standard deviation about zero: where the error leaves it, the
    filter is overconfident.
    """
    n = len(estimates)
    fig, axes = _subplots(2, n, height=5.0, sharex=True, squeeze=False)
    for j, (title, est) in enumerate(estimates.items()):
        err = np.degrees(wrap_angle(est.euler[:, 2] - sim.euler[:, 2]))
        berr = np.degrees(est.gyro_bias[:, 2] - sim.gyro_bias[:, 2])
        sd = np.degrees(est.std)
        for i, (e, s, lab) in enumerate(((err, sd[:, 2], "yaw error (deg)"),
                                         (berr, sd[:, 5], r"$b_r$ error (deg/s)"))):
            ax = axes[i, j]
            ax.fill_between(est.t, -nsigma * s, nsigma * s, color=EKF_COLOR, alpha=0.2, lw=0,
                            label=f"filter's ±{nsigma:g}σ")
            ax.plot(est.t, e, color=COLORS["measured"], lw=1.2, label="actual error")
            ax.axhline(0.0, color="0.5", lw=0.6)
            late = est.t >= est.t[0] + 2.0
            lim = max(np.abs(e).max(), nsigma * s[late].max())
            ax.set_ylim(-1.15 * lim, 1.15 * lim)
            ax.set_ylabel(lab)
        axes[0, j].set_title(title)
        axes[1, j].set_xlabel("time (s)")
        axes[0, j].set_xlim(est.t[0], est.t[-1])
    axes[0, 0].legend(loc="lower left", fontsize=7.5)
    fig.tight_layout()
    return fig


def cf_tuning_figure(grids: dict, ekf_rmse: dict | None = None):
    """Complementary-filter RMSE against its time constant, roll and pitch panels.

    Parameters
    ----------
    grids : dict of str -> pandas.DataFrame
        Label -> output of :func:`shipekf.study.tuning.tune_cf_tau`; the curve is the mean
        over seeds (deg), the marker its minimum (on ``rmse_sum_rad``).
    ekf_rmse : dict of str -> (float, float), optional
        Label (as in ``grids``) -> EKF roll and pitch RMSE (rad), drawn as dashed lines.
    """
    fig, axes = _subplots(1, 2, height=3.4, sharey=False)
    colors = [COLORS["truth"], COLORS["measured"], COLORS["alt"], COLORS["data"]]
    for k, (label, grid) in enumerate(grids.items()):
        c = colors[k % len(colors)]
        m = grid.groupby("tau_s")[["rmse_roll_rad", "rmse_pitch_rad", "rmse_sum_rad"]].mean()
        best = m["rmse_sum_rad"].idxmin()
        for i, col in enumerate(("rmse_roll_rad", "rmse_pitch_rad")):
            ax = axes[i]
            ax.plot(m.index, np.degrees(m[col]), color=c, marker="o", ms=3.0, lw=1.2,
                    label=f"CF, {label}")
            ax.plot([best], [np.degrees(m.loc[best, col])], marker="*", ms=11, color=c,
                    mec="k", mew=0.6, ls="none")
            if ekf_rmse is not None and label in ekf_rmse:
                ax.axhline(np.degrees(ekf_rmse[label][i]), color=c, ls="--", lw=1.0,
                           label=f"EKF, {label}")
    for i, name in enumerate(("roll", "pitch")):
        ax = axes[i]
        ax.set_xscale("log")
        ax.set_yscale("log")
        _plain_log_ticks(ax.xaxis)
        _plain_log_ticks(ax.yaxis, minor=True)
        ax.set_xlabel(r"CF time constant $\tau$ (s)")
        ax.set_ylabel(f"{name} RMSE (deg)")
        ax.set_title(name)
    axes[0].legend(loc="upper left", fontsize=7.5)
    fig.tight_layout()
    return fig


def error_psd_figure(f, P, band, slopes, floor=None, labels=("roll", "pitch", "yaw")):
    """The paper's Figure 8: PSD of the attitude errors (dB re 1 deg²/Hz) against frequency.

    Parameters
    ----------
    f : array_like, shape (F,)
        Frequencies (Hz); f = 0 is not drawn.
    P : array_like, shape (F, k)
        One-sided PSDs of the k errors (rad²/Hz).
    band : (float, float)
        Fit band (Hz), shaded; the least-squares line of each curve is drawn over it.
    slopes : sequence of float
        The fitted slopes (dB/decade) printed in the legend.
    floor : (array_like, array_like), optional
        A reference PSD (f, rad²/Hz) drawn dashed, e.g. integrated gyro noise.
    """
    f = np.asarray(f, dtype=float)
    P = np.asarray(P, dtype=float) * np.degrees(1.0) ** 2
    keep = f > 0
    fig, ax = _subplots(1, 1, height=4.2)
    colors = [COLORS["truth"], COLORS["measured"], COLORS["alt"]]
    inb = (f >= band[0]) & (f <= band[1])
    for i, lab in enumerate(labels):
        db = 10 * np.log10(P[:, i])
        ax.plot(f[keep], db[keep], color=colors[i], lw=1.1, label=f"{lab} ({slopes[i]:.1f} dB/decade)")
        k, b = psd_fit_db(f, P[:, i], band[0], band[1])
        ax.plot(f[inb], b + k * np.log10(f[inb]), color=colors[i], lw=2.2, alpha=0.5, ls="-")
    if floor is not None:
        ff, pf = floor
        ff = np.asarray(ff, dtype=float)
        pf = np.asarray(pf, dtype=float) * np.degrees(1.0) ** 2
        k2 = ff > 0
        ax.plot(ff[k2], 10 * np.log10(pf[k2]), color="k", ls="--", lw=1.0, label="integrated gyro noise")
    # -20 dB/decade reference through the roll curve at the band's lower edge
    i0 = np.argmin(np.abs(f - band[0]))
    fr = np.array([band[0], band[1]])
    ref0 = 10 * np.log10(P[i0, 0]) + 6.0
    ax.plot(fr, ref0 - 20.0 * np.log10(fr / band[0]), color="0.4", ls=":", lw=1.3,
            label="−20 dB/decade reference")
    ax.axvspan(band[0], band[1], color="0.85", alpha=0.35, lw=0)
    ax.set_xscale("log")
    _plain_log_ticks(ax.xaxis)
    ax.set_xlim(f[keep][0], f[-1])
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("error PSD (dB re 1 deg²/Hz)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def close_all() -> None:
    """Close every open figure (for scripts that make many)."""
    plt.close("all")




# ---------------------------------------------------------------------------- sea states (07)
SEA_ESTIMATORS = {"ekf": "EKF", "cf": "complementary filter", "accel": "accelerometer"}
"""Legend labels of the sweep's estimators (:data:`shipekf.study.sweep.ESTIMATORS`)."""


def sea_state_rmse_figure(table, axes_names=("roll", "pitch"), level: float = 0.95):
    """RMSE of each estimator against the Beaufort number, one panel per axis.

    Parameters
    ----------
    table : pandas.DataFrame
        :func:`shipekf.study.sweep.run_sweep`'s table (``beaufort``, ``estimator``,
        ``rmse_<axis>_deg``, one row per run).
    axes_names : sequence of str
        Axes to draw ("roll", "pitch", "yaw").
    level : float
        Confidence level of the Student-t interval of the mean drawn as error bars.

    Notes
    -----
    Every run is a small dot (spread sideways by estimator); the marker with error bars is
    the mean over seeds and its interval (:func:`shipekf.study.metrics.group_mean_ci`).  Log scale.
    """
    fig, axes = _subplots(1, len(axes_names), height=3.8, sharey=False, squeeze=False)
    axes = axes[0]
    names = [e for e in SEA_ESTIMATORS if e in set(table["estimator"])]
    offsets = np.linspace(-0.22, 0.22, len(names)) if len(names) > 1 else np.zeros(1)
    for ax, axis in zip(axes, axes_names):
        col = f"rmse_{axis}_deg"
        for off, name in zip(offsets, names):
            label, color = SEA_ESTIMATORS[name], estimator_color(name)
            sub = table[table["estimator"] == name]
            ax.plot(sub["beaufort"] + off, sub[col], ls="none", marker=".", ms=2.5, color=color, alpha=0.35)
            bft, stats = group_mean_ci(sub[col], sub["beaufort"], level)
            ax.errorbar(bft + off, stats[:, 0], yerr=[stats[:, 0] - stats[:, 1], stats[:, 2] - stats[:, 0]],
                        color=color, marker="o", ms=3.5, lw=1.0, capsize=2.0, label=label)
        ax.set_yscale("log")
        _plain_log_ticks(ax.yaxis, minor=True)
        ax.set_xlabel("Beaufort number")
        ax.set_ylabel(f"{axis} RMSE (deg)")
        ax.set_title(f"{axis}: runs (dots), mean and {100 * level:.0f} % interval")
        ax.set_xticks(sorted(table["beaufort"].unique()))
    axes[0].legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def consistency_figure(t, series: dict, level: float = 0.95):
    """M-run average NEES and NIS per time step against their chi-square bounds.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s).
    series : dict of str -> dict
        Tuning label -> ``{"nees": (N,), "nees_att": (N,), "nis": (N,), "tests": dict}``:
        per-step M-run averages (:func:`shipekf.study.consistency.per_step`) and the output of
        :func:`shipekf.study.consistency.consistency_tests` (for the dof and the bounds).
    level : float
        The bounds' probability, for the legend.

    Notes
    -----
    Three panels (full state, roll and pitch, innovations), each average divided by its
    degrees of freedom (1 = consistent), log scale, the bounds shaded per tuning; each title
    gives the share of steps inside the bounds per tuning (by the first word of its label),
    and one legend below the panels names the tunings.
    """
    t = np.asarray(t, dtype=float)
    fig, axes = _subplots(3, 1, height=7.2, sharex=True)
    colors = [COLORS["truth"], COLORS["measured"], COLORS["data"], COLORS["alt"]]
    titles = {"nees": "NEES, full state", "nees_att": "NEES, roll and pitch", "nis": "NIS"}
    for ax, key in zip(axes, titles):
        inside = []
        for k, (label, s) in enumerate(series.items()):
            c = colors[k % len(colors)]
            tst = s["tests"][key]
            dof = tst["dof"]
            ax.fill_between(t[[0, -1]], tst["lo"] / dof, tst["hi"] / dof, color=c, alpha=0.15, lw=0)
            ax.plot(t, np.asarray(s[key], dtype=float) / dof, color=c, lw=1.0,
                    label=label if ax is axes[0] else None)
            inside.append(f"{label.split(' ')[0]} {100 * tst['inside']:.0f} %")
        ax.axhline(1.0, color="0.4", lw=0.8, ls=":")
        ax.set_yscale("log")
        vals = np.concatenate([np.asarray(s[key], dtype=float) / s["tests"][key]["dof"] for s in series.values()])
        vals = vals[np.isfinite(vals) & (vals > 0)]
        lows = [s["tests"][key]["lo"] / s["tests"][key]["dof"] for s in series.values()]
        if vals.size:
            ax.set_ylim(bottom=0.5 * min(min(lows), np.percentile(vals, 1)))
        ax.set_ylabel("average / dof")
        ax.set_title(f"{titles[key]}; steps inside the {100 * level:.0f} % bounds (shaded): "
                     + ", ".join(inside), fontsize=9)
    axes[-1].set_xlabel("time (s)")
    axes[-1].set_xlim(t[0], t[-1])
    fig.legend(loc="lower center", ncol=len(series), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.035, 1, 1))
    return fig




def tuning_sea_figure(tables: dict, level: float = 0.95):
    """EKF tunings across sea states: NEES, full-state NEES, roll and yaw RMSE per Beaufort number.

    Parameters
    ----------
    tables : dict of str -> pandas.DataFrame
        Tuning label -> the EKF rows of a :func:`shipekf.study.sweep.run_sweep` table
        (``beaufort``, ``nees``, ``nees_att``, ``rmse_roll_deg``, ``rmse_yaw_deg``; one row per run).
    level : float
        Confidence level of the Student-t interval of the mean drawn as error bars.

    Notes
    -----
    Four panels: the runs' step-averaged roll/pitch NEES over its 2 degrees of freedom, the
    full-state NEES over 6 (dotted line: 1, consistent), the roll RMSE and the yaw RMSE (deg),
    each the mean over seeds with its interval (:func:`shipekf.study.metrics.group_mean_ci`), log
    scales.  The tunings are drawn side by side at each Beaufort number; the legend is below
    the panels.
    """
    panels = (("nees_att", 2.0, "roll/pitch NEES / 2"), ("nees", 6.0, "full-state NEES / 6"),
              ("rmse_roll_deg", 1.0, "roll RMSE (deg)"), ("rmse_yaw_deg", 1.0, "yaw RMSE (deg)"))
    fig, axes = _subplots(2, 2, height=6.4, sharex=True)
    colors = [EKF_COLOR, COLORS["measured"], COLORS["alt"], COLORS["truth"]]
    offsets = np.linspace(-0.2, 0.2, len(tables)) if len(tables) > 1 else np.zeros(1)
    for ax, (col, dof, ylabel) in zip(axes.flat, panels):
        for k, (off, (label, sub)) in enumerate(zip(offsets, tables.items())):
            bft, stats = group_mean_ci(sub[col] / dof, sub["beaufort"], level)
            ax.errorbar(bft + off, stats[:, 0], yerr=[stats[:, 0] - stats[:, 1], stats[:, 2] - stats[:, 0]],
                        color=colors[k % len(colors)], marker="o", ms=3.5, lw=1.0, capsize=2.0,
                        label=label if ax is axes.flat[0] else None)
        if col.startswith("nees"):
            ax.axhline(1.0, color="0.4", lw=0.8, ls=":")
        ax.set_yscale("log")
        _plain_log_ticks(ax.yaxis, minor=True)
        ax.set_ylabel(ylabel)
    for ax in axes[-1]:
        ax.set_xlabel("Beaufort number")
        ax.set_xticks(sorted(next(iter(tables.values()))["beaufort"].unique()))
    fig.legend(loc="lower center", ncol=min(len(tables), 2), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.025 + 0.03 * ((len(tables) + 1) // 2), 1, 1))
    return fig


# ------------------------------------------------------------------- beyond the paper (08)


def _shade(ax, t, flags, color, label=None, alpha=0.25):
    """Shade the time spans where ``flags`` is True."""
    from shipekf.filters.ekf_rules import flag_ranges

    for j, (a, b) in enumerate(flag_ranges(flags)):
        ax.axvspan(t[a], t[b], color=color, alpha=alpha, lw=0, label=label if j == 0 else None)


def recorded_estimate_figure(est, title: str | None = None, nsigma: float = 1.0):
    """An estimate of a recorded log: roll, pitch, yaw (deg) and the gyro biases (deg/s).

    Each angle panel shows the estimate (in its estimator's colour, labelled with
    ``est.name``) and its ``±nsigma`` band (when the estimate has P); samples flagged
    ``est.singular`` (pitch near ±90 deg, the Euler-angle EKF only) are shaded.
    """
    fig, axes = _subplots(4, 1, height=7.0, sharex=True)
    std = est.std
    label = ESTIMATOR_ALIASES.get(est.name.lower(), est.name)
    color = estimator_color(est.name)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[i]
        e = np.degrees(est.euler[:, i])
        if std is not None:
            s = nsigma * np.degrees(std[:, i])
            ax.fill_between(est.t, e - s, e + s, color=color, alpha=0.2, lw=0, label=f"±{nsigma:g}σ")
        ax.plot(est.t, e, color=color, lw=0.9, label=label)
        ax.set_ylabel(f"{name} (deg)")
        if est.singular is not None and est.singular.any():
            _shade(ax, est.t, est.singular, COLORS["measured"], "pitch near ±90 deg")
    for i, name in enumerate("pqr"):
        axes[3].plot(est.t, np.degrees(est.gyro_bias[:, i]), lw=1.0, label=f"$b_{name}$")
    axes[3].set_ylabel("gyro bias (deg/s)")
    axes[3].legend(loc="upper left", ncol=3, fontsize=7.5)
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, borderaxespad=0.2)
    if title:
        fig.suptitle(title, fontsize=10)
    _time_axis(axes, est.t)
    fig.tight_layout()
    return fig


def peer_error_figure(sim, estimates: dict, skip_s: float = 0.0, window_s: float = 2.0):
    """Roll and pitch errors (deg) of several estimators on one simulated run, and the error
    of their roll- and pitch-rate bias estimate (deg/s) where they estimate one.

    ``estimates``: label -> `Estimate`; an estimate whose ``gyro_bias`` is all zero has no
    bias curve.  The angle errors are drawn as their centred moving RMS over ``window_s``
    seconds (:func:`shipekf.study.metrics.moving_rms`) on a log scale, so that filters whose
    errors differ by a factor stay apart; their y-ranges are fitted after ``skip_s`` seconds.
    """
    from shipekf.study.metrics import moving_rms

    fig, axes = _subplots(3, 1, height=7.0, sharex=True)
    late = sim.t >= sim.t[0] + skip_s
    fs = (sim.t.size - 1) / (sim.t[-1] - sim.t[0])
    lows, highs = [np.inf, np.inf], [0.0, 0.0]
    for k, (label, est) in enumerate(estimates.items()):
        c = estimator_color(label, k)
        err = np.degrees(est.euler[:, :2] - sim.euler[:, :2])
        for i in range(2):
            rms = moving_rms(err[:, i], fs, window_s)
            axes[i].plot(sim.t, rms, color=c, lw=1.0, label=label)
            lows[i], highs[i] = min(lows[i], np.nanmin(rms[late])), max(highs[i], np.nanmax(rms[late]))
        if np.any(est.gyro_bias != 0.0):
            be = np.degrees(np.hypot(*(est.gyro_bias[:, :2] - sim.gyro_bias[:, :2]).T))
            axes[2].plot(sim.t, be, color=c, lw=1.0, label=label)
    for i, name in enumerate(("roll", "pitch")):
        ax = axes[i]
        ax.set_yscale("log")
        _plain_log_ticks(ax.yaxis)
        ax.set_ylim(0.7 * lows[i], 1.4 * highs[i])
        ax.set_ylabel(f"{name} error, {window_s:g} s RMS (deg)")
    axes[2].set_ylabel(r"$|(b_p, b_q)|$ error (deg/s)")
    axes[2].set_yscale("log")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=len(estimates), borderaxespad=0.2,
                   fontsize=7.5)
    axes[2].legend(loc="lower left", fontsize=7.5)
    _time_axis(axes, sim.t)
    fig.tight_layout()
    return fig


_BAR_HATCHES = (None, "///", "xx", "...")
"""The hatches of the first, second, ... setting of one estimator in :func:`grouped_bar_figure`."""


def grouped_bar_figure(table, ylabel: str, title: str | None = None, log: bool = False,
                       height: float = 3.8, fmt: str = "{:.2f}", legend_below: bool = False):
    """Grouped bars: one group per row of ``table`` (a DataFrame), one bar per column.

    Columns named in :data:`ESTIMATOR_COLORS` get their colours; a column whose colour an
    earlier one already has (another setting of the same estimator) is hatched, each further
    setting with another hatch.  Each bar is
    labelled with its value (``fmt``).  ``log`` draws a logarithmic value axis;
    ``legend_below`` puts the legend under the axes (for long or many labels).
    """
    fig, ax = _subplots(1, 1, height=height)
    groups, names = list(table.index), list(table.columns)
    width = 0.8 / len(names)
    x = np.arange(len(groups))
    seen = {}                                     # colour -> settings drawn in it so far
    for k, name in enumerate(names):
        v = table[name].to_numpy(dtype=float)
        color = estimator_color(name, k)
        n_seen = seen.get(color, 0)
        bars = ax.bar(x + (k - (len(names) - 1) / 2) * width, v, width * 0.92, label=name,
                      color=color, hatch=_BAR_HATCHES[n_seen % len(_BAR_HATCHES)], edgecolor="white", lw=0)
        seen[color] = n_seen + 1
        for b_, val in zip(bars, v):
            if np.isfinite(val):
                ax.text(b_.get_x() + b_.get_width() / 2, val, fmt.format(val), ha="center",
                        va="bottom", fontsize=6.5, rotation=90 if len(names) * len(groups) > 16 else 0)
    ax.set_xticks(x)
    ax.set_xticklabels([str(g) for g in groups], fontsize=8)
    ax.set_ylabel(ylabel)
    if log:
        ax.set_yscale("log")
        _plain_log_ticks(ax.yaxis)
    top = np.nanmax(table.to_numpy(dtype=float))
    ax.set_ylim(top=top * (3.0 if log else 1.25))
    ax.grid(axis="x", visible=False)
    if legend_below:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=min(len(names), 3), fontsize=7.5,
                  frameon=False)
    else:
        ax.legend(loc="upper left", ncol=min(len(names), 6), fontsize=7.5)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def inclination_figure(t, errors: dict, movement, singular=None, title: str | None = None,
                       window_s: float = 2.0):
    """Inclination error (deg) over time of several estimators on one recorded trial.

    ``errors``: label -> inclination error (rad), shape (N,) (NaN where there is no
    reference).  Each curve is the error's centred moving RMS over ``window_s`` seconds
    (:func:`shipekf.study.metrics.moving_rms`), so that curves that jitter sample by sample stay
    apart.  Grey: samples outside the scored movement phase; red: samples the EKF flagged
    near pitch ±90 deg (``singular``, optional).  Log scale; the legend is below the axes.
    """
    from shipekf.study.metrics import moving_rms

    t = np.asarray(t, dtype=float)
    fs = (t.size - 1) / (t[-1] - t[0])
    fig, ax = _subplots(1, 1, height=4.0)
    _shade(ax, t, ~np.asarray(movement, dtype=bool), "0.6", "not scored (rest)", alpha=0.15)
    if singular is not None and np.any(singular):
        _shade(ax, t, singular, COLORS["measured"], "EKF: pitch near ±90 deg", alpha=0.35)
    step = max(1, t.size // 4000)   # enough points for the eye, a light figure
    for k, (label, e) in enumerate(errors.items()):
        rms = moving_rms(np.degrees(np.asarray(e, dtype=float)), fs, window_s)
        ax.plot(t[::step], rms[::step], color=estimator_color(label, k), lw=1.1, label=label)
    ax.set_yscale("log")
    _plain_log_ticks(ax.yaxis)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"inclination error, {window_s:g} s RMS (deg)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=4, fontsize=7.5, frameon=False)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig




# ------------------------------------------------------------------- a filter for real motion (09)
def tilt_nees_figure(t, nees_avg, lo: float, hi: float, dof: int, n_runs: int, level: float = 0.95):
    """M-run average tilt NEES of one or more MEKF variants per sample against its chi-square band.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s).
    nees_avg : array_like or dict
        The average over ``n_runs`` runs of the tilt NEES
        (:func:`shipekf.study.realmotion.tilt_nees`), shape (N,): of one filter (labelled
        "MEKF"), or a dict from each filter's label to its average.
    lo, hi : float
        Bounds of the average (:func:`shipekf.study.consistency.chi2_bounds`).
    dof, n_runs : int
        Degrees of freedom of one NEES, number of runs (for the labels).
    """
    t = np.asarray(t, dtype=float)
    curves = nees_avg if isinstance(nees_avg, dict) else {"MEKF": nees_avg}
    fig, ax = _subplots(1, 1, height=3.4 + 0.25 * len(curves))
    ax.fill_between(t[[0, -1]], lo / dof, hi / dof, color="0.5", alpha=0.15, lw=0,
                    label=f"{100 * level:.0f} % band of the {n_runs}-run average")
    for k, (label, avg) in enumerate(curves.items()):
        v = np.asarray(avg, dtype=float) / dof
        inside = float(np.mean((v >= lo / dof) & (v <= hi / dof)))
        c = ESTIMATOR_COLORS["MEKF"] if k == 0 else _EXTRA_COLORS[k % len(_EXTRA_COLORS)]
        ax.plot(t, v, color=c, lw=0.8, label=f"{label}: {100 * inside:.2f} % of samples inside")
    ax.axhline(1.0, color="0.4", lw=0.8, ls=":")
    ax.set_yscale("log")
    _plain_log_ticks(ax.yaxis)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("average NEES / dof")
    ax.set_xlim(t[0], t[-1])
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=1, fontsize=7.5, frameon=False)
    fig.tight_layout()
    return fig


def heave_filter_figure(corner_periods=(40.0, 80.0, 160.0), delayed_cutoff_hz: float = 1.0 / 30.0,
                        period_range=(3.0, 40.0)):
    """The heave filters' responses from true to estimated heave against the wave period:
    amplitude (left) and phase (right; negative: the estimate lags).

    Parameters
    ----------
    corner_periods : sequence of float
        Corner periods (s) of the real-time filter drawn
        (:func:`shipekf.filters.mru.heave_filter_response`).
    delayed_cutoff_hz : float
        The delayed heave's high-pass (:func:`shipekf.filters.mru.delayed_heave_response`).
    period_range : (float, float)
        Wave periods drawn (s).
    """
    from shipekf.filters.mru import delayed_heave_response, heave_filter_response

    T = np.geomspace(period_range[0], period_range[1], 500)
    f = 1.0 / T
    fig, axes = _subplots(1, 2, height=3.4)
    for k, Tc in enumerate(corner_periods):
        H = heave_filter_response(f, Tc)
        c = plt.cm.viridis(k / max(1, len(corner_periods) - 1) * 0.8)
        axes[0].plot(T, np.abs(H), color=c, lw=1.2, label=f"real time, corner {Tc:g} s")
        axes[1].plot(T, np.degrees(np.angle(H)), color=c, lw=1.2)
    W = delayed_heave_response(f, delayed_cutoff_hz)
    axes[0].plot(T, W, color=COLORS["measured"], ls="--", lw=1.3,
                 label=f"delayed, $f_h$ = 1/{1 / delayed_cutoff_hz:.0f} Hz")
    axes[1].plot(T, np.zeros_like(T), color=COLORS["measured"], ls="--", lw=1.3)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("wave period (s)")
        ax.set_xticks([3, 5, 10, 20, 40])
        ax.xaxis.set_major_formatter(mpl.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(mpl.ticker.NullFormatter())
    axes[0].axhline(1.0, color="0.6", lw=0.7)
    axes[0].set_ylabel("|estimated / true heave|")
    axes[1].set_ylabel("phase (deg; < 0: the estimate lags)")
    axes[0].legend(fontsize=7.5, frameon=False)
    fig.tight_layout()
    return fig


def heave_series_figure(t, truth, realtime, delayed, window=(600.0, 800.0)):
    """True, real-time and delayed heave (top) and the two errors (bottom) over a window.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time (s).
    truth, realtime, delayed : array_like, shape (N,)
        Heave (m); ``delayed`` NaN where it does not exist.
    window : (float, float)
        Time span drawn (s).
    """
    t = np.asarray(t, dtype=float)
    m = (t >= window[0]) & (t <= window[1])
    fig, axes = _subplots(2, 1, height=4.6, sharex=True, gridspec_kw={"height_ratios": [1.6, 1]})
    axes[0].plot(t[m], np.asarray(truth)[m], color=COLORS["truth"], lw=1.4, label="true")
    axes[0].plot(t[m], np.asarray(realtime)[m], color=COLORS["alt"], lw=1.0, label="real time")
    axes[0].plot(t[m], np.asarray(delayed)[m], color=COLORS["measured"], lw=0.9, ls="--", label="delayed")
    axes[1].plot(t[m], (np.asarray(realtime) - truth)[m], color=COLORS["alt"], lw=0.9)
    axes[1].plot(t[m], (np.asarray(delayed) - truth)[m], color=COLORS["measured"], lw=0.9, ls="--")
    axes[0].set_ylabel("heave (m)")
    axes[1].set_ylabel("error (m)")
    axes[1].set_xlabel("time (s)")
    axes[1].axhline(0.0, color="0.6", lw=0.7)
    axes[0].legend(ncol=3, fontsize=8, frameon=False, loc="lower right", bbox_to_anchor=(1.0, 1.0),
                   borderaxespad=0.2)          # above the axes: the crests reach the top
    fig.tight_layout()
    return fig


def heave_error_psd_figure(fs: float, truth, errors: dict, fmax: float = 0.5):
    """Welch spectra of the true heave and of each estimate's error (m^2/Hz) against frequency.

    Parameters
    ----------
    fs : float
        Sampling rate (Hz).
    truth : array_like, shape (N,)
        True heave (m), finite.
    errors : dict
        Label (str) to an error series (m), shape (N,), finite.
    fmax : float
        Highest frequency drawn (Hz).
    """
    from scipy import signal

    fig, ax = _subplots(1, 1, height=3.4)
    n = min(len(truth), int(round(200.0 * fs)) * 2)
    f, P = signal.welch(np.asarray(truth, dtype=float), fs=fs, nperseg=n // 2)
    keep = (f > 0) & (f <= fmax)
    ax.loglog(f[keep], P[keep], color=COLORS["truth"], lw=1.3, label="true heave")
    styles = [(COLORS["alt"], "-"), (COLORS["measured"], "--"), (COLORS["data"], ":")]
    for k, (label, e) in enumerate(errors.items()):
        f, P = signal.welch(np.asarray(e, dtype=float), fs=fs, nperseg=n // 2)
        c, ls = styles[k % len(styles)]
        ax.loglog(f[keep], P[keep], color=c, ls=ls, lw=1.1, label=f"error, {label}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("PSD (m$^2$/Hz)")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def manoeuvre_figure(t, truth, estimates: dict, flagged: str, span=None, nsigma: float = 2.0, ylim_deg: float = 1.0):
    """A record with a manoeuvre: the true roll and pitch (deg), then each axis's error (deg) of
    every estimate in ``estimates`` (label -> estimate with ``euler``), with the ``±nsigma`` band of
    ``estimates[flagged]`` and the spans where that estimate's ``manoeuvre`` flag is set and
    where its ``valid`` flag is not; ``span`` = (start, end) s of the manoeuvre, marked on every
    panel.  Errors are clipped to ``±ylim_deg`` for display."""
    fig, axes = _subplots(3, 1, height=7.0, sharex=True)
    for i, name in enumerate(("roll", "pitch")):
        axes[0].plot(t, np.degrees(truth[:, i]), lw=0.8, label=f"true {name}")
    axes[0].set_ylabel("angle (deg)")
    axes[0].legend(loc="upper left", ncol=2)
    ref = estimates[flagged]
    for i, name in enumerate(("roll", "pitch")):
        ax = axes[1 + i]
        s = nsigma * np.degrees(ref.std[:, i])
        ax.fill_between(t, -s, s, color=estimator_color(flagged), alpha=0.15, lw=0,
                        label=f"±{nsigma:g}σ stated by {flagged}")
        for k, (label, est) in enumerate(estimates.items()):
            e = np.degrees(wrap_angle(est.euler[:, i] - truth[:, i]))
            ax.plot(t, np.clip(e, -ylim_deg, ylim_deg), lw=0.8, color=estimator_color(label, k), label=label)
        _shade(ax, t, ~ref.valid, COLORS["measured"], f"{flagged}: not valid", alpha=0.12)
        _shade(ax, t, ref.manoeuvre, COLORS["alt"], f"{flagged}: manoeuvre", alpha=0.25)
        ax.set_ylim(-ylim_deg, ylim_deg)
        ax.set_ylabel(f"{name} error (deg)")
    if span is not None:
        for ax in axes:
            for x in span:
                ax.axvline(x, color="k", lw=0.6, ls=":")
    axes[1].legend(loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=3, borderaxespad=0.2, fontsize=7.5)
    _time_axis(axes, t)
    fig.tight_layout()
    return fig
