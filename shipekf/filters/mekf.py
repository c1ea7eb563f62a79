r"""The recommended attitude filter: a multiplicative (error-state) quaternion EKF.

Not the paper's filter (that is :mod:`shipekf.filters.ekf`, kept as the faithful
reproduction): this one is built for real motion, a hull in waves or a sensor in the hand,
where the accelerometer measures far more than gravity.  It uses only what a filter on a real
ship has: the IMU samples, the datasheet figures and, when known, the mounting (the lever arm
of the sensor from the centre of rotation).  No sea state and no truth.

State
-----
Nominal: the attitude quaternion :math:`\hat q` (Hamilton, ``[w, x, y, z]``, body to earth,
:mod:`shipekf.core.conventions`), the gyro bias :math:`\hat{\mathbf b}` (rad/s, body frame)
and the earth-frame velocity :math:`\hat{\mathbf v}` of the *sensor* (m/s) obtained by
integrating the specific force.  Error state (9): the attitude error as a rotation vector in
the **earth** frame, :math:`R = \operatorname{Exp}(\delta\boldsymbol\theta)\hat R`
(Markley 2003; Sola 2017, "global" error), :math:`\delta\mathbf b` and
:math:`\delta\mathbf v`.  The earth-frame error keeps yaw apart: a rotation about the vertical
changes the ZYX yaw by exactly its angle, so without a heading sensor only
:math:`\delta\theta_z` grows, and a magnetometer measures :math:`\delta\theta_z` alone.

Prediction from :math:`t_{k-1}` to :math:`t_k` with :math:`\hat{\boldsymbol\omega} =
\boldsymbol\omega_k - \hat{\mathbf b}`: the gyro sample stamped :math:`t_k` is taken as the
mean rate over :math:`(t_{k-1}, t_k]`, the convention of an integrating IMU (and of VQF).  On
BROAD's hand-held trials, taking it as the rate at :math:`t_{k-1}` instead lags the estimate by
one sample, which at 100-180 deg/s costs more than the whole tilt error of VQF:

.. math::
    \hat q \leftarrow \hat q\otimes\operatorname{Exp}(\hat{\boldsymbol\omega}\,\Delta t),
    \qquad
    \hat{\mathbf v} \leftarrow e^{-\Delta t/\tau_v}\hat{\mathbf v}
        + \Delta t\,(\hat R\,\mathbf f_{k-1} + \mathbf g^n),

and, to first order in :math:`\Delta t`, the error dynamics

.. math::
    \delta\dot{\boldsymbol\theta} = -\hat R\,\delta\mathbf b - \hat R\,\mathbf n_g,\qquad
    \delta\dot{\mathbf b} = \mathbf n_b,\qquad
    \delta\dot{\mathbf v} = -[\hat R\mathbf f]_\times\,\delta\boldsymbol\theta
        - \delta\mathbf v/\tau_v + \hat R\,\mathbf n_a,

with :math:`\Phi = I + F\Delta t` and :math:`Q = \operatorname{diag}(N_g^2, K_g^2, N_a^2)
\,\Delta t` (gyro angle random walk, bias random walk, accelerometer velocity random walk;
the rotation by :math:`\hat R` leaves isotropic noise isotropic).  The leak
:math:`\tau_v` keeps an accelerometer bias or a slow change of speed from building up a
velocity the measurement below would blame on the attitude.

Acceleration handling: a zero-mean velocity
--------------------------------------------
A hull in waves, like a hand in a lab, goes nowhere on average: the velocity of its centre of
rotation oscillates about zero (about the ship's constant speed, which integrating the
specific force from rest does not see).  A tilt error :math:`\delta\boldsymbol\theta` makes
the integrated velocity drift by :math:`g\,\delta\theta\,t`, which this pseudo-measurement
catches long before an accelerometer average would:

.. math:: \mathbf 0 = \mathbf v_c + \mathbf e, \qquad
          \mathbf v_c = \mathbf v - R(\boldsymbol\omega\times\mathbf r^b),

where :math:`\mathbf r^b` is the lever arm: the sensor's velocity minus the velocity its
rotation about the centre gives it.  Its derivative is exactly the lever-arm acceleration
:math:`R(\dot{\boldsymbol\omega}\times\mathbf r + \boldsymbol\omega\times(\boldsymbol\omega
\times\mathbf r))`, so the compensation needs no differentiated gyro.  Linearised,

.. math:: H = \big[\,[\hat R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times,\
          -\hat R[\mathbf r]_\times,\ I_3\,\big]

(with the yaw column of the first block set to zero, see *Heading*).

The error :math:`\mathbf e` is the motion itself: coloured, of standard deviation
:math:`\sigma_v` and correlation time :math:`T_v`.  Used at every update it is given the
*equivalent white* variance :math:`2\sigma_v^2 T_v f_u` at an update rate :math:`f_u`
(the same spectral level at low frequency), not :math:`\sigma_v^2`, which would count the
motion's one independent value per :math:`2T_v` seconds :math:`2T_v f_u` times.

The level of the velocity error
-------------------------------
How much motion the velocity carries differs by orders of magnitude between a hand (a few
tenths of a metre per second, periods of one to three seconds) and a hull in a rough sea
(metres per second, periods of ten seconds), and with it the level the pseudo-measurement
must be given: too low and the wave-band velocity leaks into the attitude, too high and the
tilt is left to the gyro.  With ``velocity_adapt`` (the default) the level is taken from the
data, causally: running averages (time constant ``adapt_time``) of the mean square
:math:`\overline{v_h^2}` of the horizontal innovation (the centre-of-rotation velocity) and of
its period :math:`T_p` (twice the mean interval between the zero crossings of its projection
on the principal axis of its running 2 x 2 second moment) give

.. math:: L = c\,\overline{v_h^2}\,T_p^2 / (1\ \mathrm{s}), \qquad R_v = L f_u,

with the gain :math:`c` (``velocity_gain``) tuned once, on training runs (the chapter *A filter
for real motion* says which).  :math:`\overline{v_h^2}T_p^2` is, up to :math:`4\pi^2`, the
variance of the horizontal displacement: the rule trusts the velocity less the farther the
platform sways.  The averages start from ``velocity_std`` and a 5 s period, weighted as
``adapt_prior_s`` seconds of data, with the weight of a running mean of time constant
``adapt_time`` (a cumulative mean until that has passed).  The mean square takes that weight at
every update, so it is the data's own within seconds (on the paper's gravity-only scenario,
where the velocity carries almost no motion, a level that stayed at its start value for a
minute left the tilt to the gyro for most of the 90 s record).  The period takes it only at a
zero crossing, so it follows far more slowly (the limits below); the period is clamped to
0.2-60 s.

The period is that of the motion's principal axis so that it does not depend on the heading
of the earth frame, which the filter may not know.  Counted per earth axis, as first done,
the crossings of a hull whose surge lay along one axis came mostly from the other axis's
small, fast sway, which pulled :math:`T_p` down and the level with it, so that the tilt error
depended on the frame's heading: on four development runs (seeds 3303-3306) of the Beaufort 8
hull (head seas,
sensor 30 m forward, with a magnetometer, so that the frame is the true one) the worst-axis
RMSE averaged 0.088 deg, and 0.062 deg with the frame turned by 30 deg (``mag_declination``);
with the principal axis 0.070 and 0.069 deg, and without the magnetometer (the frame's
heading drifting) 0.067 deg before and 0.056 after.  On another 24 development runs (the six
cases, seeds 3307-3310) the mean went from 0.052 to 0.048 deg and the worst from 0.087 to 0.071 deg
with the lever arm given, and stayed at 0.052 deg without it.  Two limits.  The period moves
only at a crossing, by the running mean's weight, so it takes hundreds of crossings to
forget its 5 s start (the mean square takes ``adapt_time``), and one axis has half the
crossings of two (a straight 10 s oscillation read 5.2 s after a minute, 6.0 s after ten
and 8.5 s after an hour; a 2 s one 4.2, 2.9 and 2.0 s): on a hull of long periods the level
stays below the data's for minutes, and ``velocity_gain`` is tuned with that behaviour in
place.  And on a circular motion (a turntable, a hand moving in circles) the
principal axis follows the vector and its projection hardly changes sign, so the period stays
near its start (a circle of 8 s: 5.2 s after an hour).  Keeping the axis still while the
motion has none (the difference of its principal second moments below 3 % or 20 % of their
sum) cured the circle but cost the development hulls in beam seas (Beaufort 9, worst-axis
mean 0.063 to 0.068 and 0.077 deg) and brought the dependence on the frame back, so it was
not kept.

A zero-mean displacement
------------------------
The equivalent-white variance above spreads the velocity's wave-band power evenly over all
frequencies, and at the low frequencies where a tilt error shows (a drift) it over-states it
by far: a velocity that is the derivative of a bounded displacement has almost no power
there.  The filter is then accurate (its gains are tuned on training runs) but its covariance
is several times its error (the chapter *A filter for real motion*, *Consistency*).  With
``zero_mean="displacement"`` three more error states hold the displacement
:math:`\mathbf p` of the centre of rotation, integrated from its velocity (trapezoid rule,
leak :math:`\tau_p`):

.. math:: \dot{\mathbf p} = \mathbf v - R(\hat{\boldsymbol\omega}\times\mathbf r)
          - \mathbf p/\tau_p, \qquad
          \delta\dot{\mathbf p} = H\,\delta\mathbf x_{1..9} - \delta\mathbf p/\tau_p,

with :math:`H` the centre-velocity Jacobian above, and the pseudo-measurement is
:math:`\mathbf 0 = \mathbf p + \mathbf e` in place of the velocity's.  A tilt error now
shows as :math:`g\,\delta\theta\,t^2/2`, and the error :math:`\mathbf e`, the platform's
displacement, has the level :math:`L = c\,\overline{x_h^2}\,T_p` (m^2 s, ``displacement_gain``
c) from the same running averages, now of the displacement.  The rate-proportional gyro error
is then needed only above a knee (``gyro_scale_knee``, 0.2 rad/s in
:meth:`shipekf.MekfConfig.displacement_model`): at a hull's rates its extra process noise buys a
little accuracy at the price of a covariance several times the error, and this variant gives
that up.

Bias at the mean attitude
-------------------------
A gyro-bias error :math:`\delta\mathbf b` tilts the estimate at the rate :math:`-R\,\delta\mathbf b`:
the horizontal part of :math:`R` is the body axes' tilt, which on a hull oscillates with the
roll and pitch.  The body-vertical bias, which nothing else observes without a heading sensor,
thus seems to show as a tilt drift modulated by the roll, and the wave-band displacement,
coherent with the roll (sway and roll are responses to the same waves), correlates with that
regressor: the update rectifies the product into a false vertical bias.  On a hull without any
sensor error (zero noise and biases), at Beaufort 6 and 7 in oblique seas, the displacement
variant's vertical bias wandered to 60-130 deg/h and its tilt kept a 0.035 deg offset (RMS
0.045 deg, against 0.013 deg with the bias states frozen; these figures and the 0.014-0.015 deg
below were measured with the earlier per-axis period of *The level of the velocity error*).  With ``bias_attitude_tau`` > 0 the
bias columns of :math:`F` (the attitude rows' :math:`-R` and the displacement rows' lever-arm
term :math:`-R[\mathbf r]_\times`) use :math:`\bar R = R_z(\hat\psi)\,\overline{R_z(-\hat\psi)R}`,
the current heading with the running mean (time constant ``bias_attitude_tau``; a cumulative
mean until it has passed) of the heading-free attitude, in place of :math:`R`: the information a mean heel or
trim carries on the vertical bias is kept, the wave-band one, which is false, is not; an
observability constraint in the same spirit as *Heading*.  On the same sensor-free hulls the
tilt RMS falls to 0.014-0.015 deg.  The part of the true :math:`-R\,\delta\mathbf b` left out,
a wave-band tilt of amplitude :math:`|\delta b_z|\,\phi_0/\omega_0` (0.01 deg for a 0.1 deg/s
bias and 4 deg of roll at a 10 s period), is left out of P too (adding it to the reported P,
:math:`[I, -D]\,P\,[I, -D]^T` with :math:`D` the wave-band integral of :math:`R-\bar R`, was
tried and removed: :meth:`shipekf.MekfConfig.wave_model` leaves it out, and its tilt NEES is close to
its degrees of freedom without it).

The mean attitude is not enough on a hull that floats upright: its mean heel and trim are
hundredths of a degree, smaller than the filter's own tilt error, so the coupling of the
vertical bias into the tilt that the filter computes is mostly that error, a second-order
product the linearisation takes for information.  On the development hulls the runs whose tilt
NEES was 3-4 times its degrees of freedom were those with a large turn-on bias about the
vertical (0.2-0.3 deg/s), which the filter estimated with the wrong sign and a standard
deviation a quarter of its error; putting that component back to its prior once the tilt had
converged (tried, removed) did not cure it, the false confidence came back within 100 s.  With
``bias_upright`` the bias columns use the current heading alone, :math:`\bar R =
R_z(\hat\psi)`: the vertical bias then drives the yaw (and, through a horizontal lever arm,
the displacement) but not the tilt, and keeps nearly its prior, and a drift
of the tilt, whatever its cause, is taken up by the horizontal biases (which reach every
horizontal direction).  The price is a mis-modelled mapping of the vertical bias on a hull
with a standing list (a fraction sin(list) of it), which the horizontal biases absorb.

A wave-motion model of the displacement
---------------------------------------
With ``displacement_spectrum="wave"`` (:meth:`shipekf.MekfConfig.wave_model`) the horizontal
displacement is no longer a white error but the state of a resonator per earth axis
(Fossen's wave filter of dynamic positioning), four more error states
:math:`(x_a, u_a)`:

.. math:: \dot x_a = u_a, \qquad \dot u_a = -\omega_0^2 x_a - 2\zeta\omega_0 u_a + w_a,
          \qquad E[\mathbf w\mathbf w^T] = 4\zeta\omega_0^3\,\Sigma_h\,\delta(t),

whose stationary covariance is :math:`\Sigma_h` in continuous time (the filter's first-order
step, :math:`\Phi = I + Fh`, adds about :math:`h\omega_0/2\zeta` to it: 4 % at an 8 s period and
100 Hz; :math:`\omega_0` is kept at or below :math:`\zeta/h`, half the rate at which that step
would be unstable), and the horizontal pseudo-measurement becomes
:math:`0 = p_a - x_a + e_a`, with a white residual :math:`e_a` of level
:math:`c_e\,\overline{x_h^2}\,T_p` (``wave_residual_gain``); the vertical keeps the white
error.  :math:`\omega_0 = 2\pi/T_p`, and :math:`\Sigma_h` is the running 2 x 2 covariance of the
displacement.  Those statistics are taken after two first-order high-passes
(``stat_highpass``, 5 s): the integrated displacement also carries the filter's own slow drift,
which on a Beaufort 4 hull was most of it (RMS 0.22 m against a true 0.06 m, and the
per-axis zero-crossing period of that time up to its 60 s clamp against a true 4 s); after the high-pass the period is
:math:`2\pi\sqrt{\overline{x_h^2}/\overline{v_h^2}}` of the high-passed displacement and
velocity.

Heading
-------
With magnetometer samples (``ImuData.mag``) the tilt-compensated yaw
(:func:`shipekf.sensors.magnetometer.tilt_compensated_yaw` at the filter's roll and pitch)
measures the yaw, but through the filter's tilt: with :math:`\hat{\mathbf m} = \hat R\tilde{\mathbf m}`
the field in the estimated earth frame and :math:`m_h^2 = \hat m_x^2 + \hat m_y^2`, its
innovation is, to first order, :math:`H\,\delta\boldsymbol\theta` with

.. math:: H = \big[-\hat m_x\hat m_z/m_h^2,\ -\hat m_y\hat m_z/m_h^2,\ 1\big],

tilt columns of size :math:`\tan I` (1.7 at an inclination of 60 deg): a tilt error of
10 deg is a heading error of 17 deg.  Three rules follow.

* No heading update until the tilt has converged: the standard deviations of both horizontal
  attitude errors (earth x and y: roll and pitch near level) below ``mag_tilt_std`` (1 deg);
  once open, the gate stays open.  Until then the yaw starts from the first sample's heading
  with the uninformative ``yaw_std``, so the first update sets it.  On a hull the first tilt can
  be 20 deg off (a sensor far from the centre of rotation); the earlier filter updated the yaw
  without a gate for its first ``mag_reference_s`` seconds from such a tilt, then its gate
  (with :math:`P_{zz}` alone) rejected almost every sample, and the vertical gyro bias ran away
  (Beaufort 7, sensor 40 m forward: tilt 23 deg off, bias 20000 deg/h).
* The innovation variance holds the tilt's share, :math:`S = HPH^T + \sigma_m^2`, for the
  chi-square gate (``MAG_GATE``) and the update.
* The heading corrects the yaw and the gyro bias along the vertical, nothing else: a
  *consider* (Schmidt-Kalman) update in which every other error (the tilt, the
  horizontal bias, the velocity and displacement states) is considered, not estimated.  With
  :math:`\mathbf u = PH^T`, :math:`S = H\mathbf u + \sigma_m^2` and
  :math:`\mathbf g = \hat R^T\mathbf e_z` (the vertical in the body frame, about which a bias
  turns the yaw; also in the wave model, whose error dynamics put the bias columns at
  :math:`\bar R`: with :math:`\bar R`'s vertical here instead, the body z axis under
  ``bias_upright``, its tilt on the second set of development runs below was 0.0395 deg instead of
  0.0376), the gain is
  :math:`K_{\theta_z} = u_{\theta_z}/S`, :math:`K_b = \mathbf g\,(\mathbf g^T\mathbf u_b)/S`
  and zero elsewhere, and :math:`P` is updated in Joseph form with the full :math:`H`,
  :math:`P - K\mathbf u^T - \mathbf u K^T + S\,KK^T`, which is the covariance of that gain's
  error whatever the gain.  So the filter keeps the correlation the update creates between
  the yaw and the tilt errors, and the next update knows that the tilt's share of the
  heading's error is the same error again, not fresh noise.
  Two earlier forms failed.  The update of :math:`\delta\theta_z` alone
  (:math:`\mathbf e_z^T`) with the tilt's share counted as white noise took that slow error
  for independent at every sample: on the development hulls (the six cases, seeds
  3301-3308, two sets of 24 runs) the wave model's yaw NEES averaged 1.9 and 2.9 (9.9 in one
  Beaufort 8 case) and its yaw RMSE 0.052 and 0.060 deg; with the consider update 0.55 and
  0.64, and 0.035 and 0.039 deg (the general model's yaw RMSE 0.064 and 0.063 deg, then 0.046
  and 0.050, with the earlier per-axis period of *The level of the velocity error*).  And the full :math:`H` in an optimal update made the magnetometer a tilt
  sensor: on BROAD's real magnetometer, whose errors are correlated in time and not the 2 deg
  white noise the filter assumes, the inclination error went from under 1.1 deg without it
  (the filter of that time) to 44-76 deg;
  gains on every state but the tilt still gave 1.1-3.1 deg, and gains on the yaw and the
  biases alone none of that, so the velocity states carried it.  With the consider update,
  BROAD's inclination with the magnetometer is within a few hundredths of a degree of that
  without it (the chapter *A filter for real motion*, *Heading with a magnetometer*, has the
  figures).

Disturbed samples are skipped: a field whose magnitude differs from the reference (the median of
the first ``mag_reference_s`` seconds of :class:`shipekf.MekfConfig`) by more than
``mag_norm_tol``, or whose innovation fails the gate.  Without a magnetometer there is no yaw
measurement at all: the yaw variance grows with the gyro's angle random walk and the bias
uncertainty, and the estimate is honest about it.

The velocity model would otherwise leak heading information: a yaw error turns the
horizontal acceleration (and the lever-arm velocity) into a velocity error, so the linearised
filter "observes" yaw through :math:`[\hat R\mathbf f]_\times` and
:math:`[\hat R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times`.  That information is false:
it comes from the measured force's noise and from the wave-band part of the velocity, which the
equivalent-white variance under-states at wave frequencies.  The yaw columns
(:math:`\delta\theta_z`) of those two blocks are therefore set to zero, an observability
constraint in the spirit of Huang, Mourikis & Roumeliotis (2010): the pseudo-measurement
constrains the tilt and the biases, never the heading.

Gyro errors that grow with the rate
-----------------------------------
A datasheet's noise density and bias stability describe a gyro at modest rates.  A scale
factor or axis misalignment error of a fraction :math:`\epsilon` turns a rotation at
:math:`|\boldsymbol\omega|` into an attitude drift :math:`\epsilon|\boldsymbol\omega|`; a
filter that does not know it trusts its gyro during a fast turn and is then slow to let the
velocity model correct it.  It is modelled as attitude process noise of density
:math:`s_g|\hat{\boldsymbol\omega}|` (``gyro_scale_noise``): small on a hull (a few deg/s),
dominant in a hand.  Small is not nothing: on the simulated hulls, whose gyro has no scale-factor
or misalignment error, it still changes the general model's results (the chapter *A filter for
real motion*, its ablation), as extra process noise that the velocity model's coloured error calls for,
not as a model of an error that is there.

Rest
----
When the sensor is still, two measurements are exact: the velocity is zero and the gyro
reads its bias.  The rest test low-passes gyro and accelerometer (time constant
``rest_filter_tau``) and calls a sample rest once every axis of both has stayed within
``rest_gyro_th`` and ``rest_accel_th`` of its value at the start of the quiet stretch for
``rest_time`` seconds (causal, O(1) per sample).  At rest, in place of the velocity model's
update: :math:`\mathbf 0 = \mathbf v + \mathbf e` with standard deviation ``zupt_std``, and
:math:`\bar{\boldsymbol\omega} = \mathbf b + \mathbf e` (the low-passed gyro) with the
equivalent-white variance :math:`N_g^2 f_u`.  Bias estimation thus works at rest (from the
gyro itself, all three axes) and in motion (from the velocity model, through the tilt).
The thresholds are tight (0.1 deg/s, 0.02 m/s^2), and the stretch is long: 5 s, half the
period of a 10 s wave, so that the lull of a slow hull near the crest of its motion, where
rates and accelerations change least, does not pass for rest.  With 2 s, as first chosen, a
hull at Beaufort 4 moved more than the thresholds and was never called at rest (tested), but the
246 m tanker of ``scenarios/tanker.toml`` was, for a few seconds in all, on 20 of 44
development runs (seeds 3411-3421, its four cases), and on one a sensor 50 m from the centre of
rotation, with no lever arm given, took those zero-velocity updates for a tilt error and was
0.2 deg off for minutes; with 4 s and 5 s no run had a rest sample.  On BROAD's trials the
longer stretch moved the inclination error by a few per cent of VQF's.  A hull in a flat calm
may still be called at rest, where the error of doing so is as small as the motion, and so may a
hull in a long swell, whose lulls outlast the stretch: the 30 s swell runs of the chapter
*Heave* are, for a few seconds of most runs (when that happens within the hull test's window,
the switch keeps the general model; on most of those runs it happened later).

Two models and the hull switch
------------------------------
The fields of :class:`MekfConfig` describe one model.  Its defaults are the *general* model
(the zero-mean velocity above, for any platform); :meth:`shipekf.MekfConfig.wave_model` is the *hull*
model (the wave resonator and the upright bias columns), the more accurate and the better
calibrated on a hull and made for one.  With ``hull_switch`` (the default) :func:`shipekf.run_mekf`
chooses between them from the data: the general model's estimate over the first
``hull_window`` seconds, and the gyro over them, go through the hull test of
:mod:`shipekf.filters.motion_profile` (never at rest, slow turns, near upright); when it passes,
the output is the hull model's (:meth:`shipekf.MekfConfig.hull_config`, run from the first
sample) from the first sample after the window before which the two models' tilts have agreed
for ``hull_settle`` seconds, otherwise the general model's throughout.  The output before the
switch cannot depend on it, so it is the general model's either way; each output still uses
samples up to its own time only.  On a hull the cost is the hull model's plus the general
model's over the window; when the two agree later, the general model's over heads twice as long
each time (in all less than four times the switch's samples), and on a record where they never
agree, the general model's over the whole record as well, after heads of less than its length.

Update and reset
----------------
Joseph-form update, :math:`P \leftarrow (I-KH)P(I-KH)^T + KRK^T`, symmetrised; then the
error is folded into the nominal state, :math:`\hat q\leftarrow\operatorname{Exp}
(\delta\boldsymbol\theta)\otimes\hat q`, :math:`\hat{\mathbf b}\mathrel{+}=\delta\mathbf b`,
:math:`\hat{\mathbf v}\mathrel{+}=\delta\mathbf v`.  P is kept as it is: the
reset Jacobian :math:`I + \tfrac12[\delta\boldsymbol\theta]_\times` is a second-order
correction that is valid only for small errors, and with an unobserved yaw (variance up to
:math:`\pi^2`) it would pour the yaw variance into roll and pitch at every reset, where the
velocity update would then "measure" it, a false heading information (tested).  Every output at :math:`t_k` uses samples up to
:math:`t_k` only, with two exceptions at the start: the magnetometer's reference field is the
median over the first ``mag_reference_s`` seconds, and the update rate is capped at the
record's median sample rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numba import njit   # error_model="numpy": a zero pivot gives inf/NaN (then reported), not an exception

from shipekf.core.conventions import G, quat_from_euler
from shipekf.core.validate import check_range, check_vector
from shipekf.filters.estimate import Estimate
from shipekf.filters.motion_profile import HullTest, hull_test, settle_index, tilt_agreement
from shipekf.sensors.datasheet import DEG, si
from shipekf.sensors.imu_data import ImuData
from shipekf.sensors.magnetometer import tilt_compensated_yaw

__all__ = ["MekfConfig", "MekfEstimate", "run_mekf", "hull_test_of", "mekf_jacobians", "centre_velocity", "quat_exp"]

N_ERR = 9
"""Error-state dimension: attitude (3), gyro bias (3), velocity (3)."""
ZERO_MEAN = ("velocity", "displacement")
"""The choices of ``MekfConfig.zero_mean``."""
DISPLACEMENT_SPECTRA = ("white", "wave")
"""The choices of ``MekfConfig.displacement_spectrum``."""
MAG_GATE = 16.0
"""Chi-square gate (1 dof) on the magnetometer yaw innovation, against its variance with the
tilt's share (module docstring, *Heading*)."""


_HULL_MODEL = {"zero_mean": "displacement", "displacement_spectrum": "wave", "wave_damping": 0.1,
               "stat_highpass": 5.0, "bias_attitude_tau": 30.0, "bias_upright": True, "gyro_scale_knee": 0.2,
               "velocity_leak": 60.0, "displacement_leak": 40.0, "hull_switch": False}
"""The fields :meth:`MekfConfig.wave_model` and :meth:`MekfConfig.hull_config` set."""


@dataclass(frozen=True)
class MekfConfig:
    """Settings of :func:`run_mekf` (SI units, radians).

    Parameters
    ----------
    lever_arm : 3 floats
        Sensor position relative to the centre of rotation, body frame (m), each in
        [-200, 200]; (0, 0, 0) when unknown.
    gyro_noise_density : float
        N_g (rad/s/sqrt(Hz)), in [0, 0.1]; default the MTi-600 datasheet's.
    gyro_bias_walk : float
        K_g (rad/s/sqrt(s)), in [0, 0.1]; default the datasheet's in-run bias stability over
        sqrt(3600 s).
    accel_noise_density : float
        N_a (m/s^2/sqrt(Hz)), in [0, 1]; default the datasheet's.
    gyro_bias_std : float
        Initial bias standard deviation (rad/s), in (0, 0.2]; default 0.2 deg/s.
    tilt_std, yaw_std : float
        Initial attitude standard deviations (rad): roll/pitch about the first accelerometer
        tilt, in (0, pi], default 20 deg; yaw, in (0, pi], about 0, or with a magnetometer about
        the first sample's heading until the first heading update.  The first sample's tilt is off by the platform's acceleration: on a hull at
        Beaufort 8 with the sensor 30 m from the centre of rotation it was off by 17-20 deg,
        and a start at 5 deg left the filter over-confident and 0.5 deg off after 200 s.
    velocity_std : float
        sigma_v, the RMS velocity of the centre of rotation about its mean (m/s), in (0, 100]:
        the fixed level (``velocity_adapt=False``) and the start value of the adapted one,
        with ``zero_mean="velocity"`` (with ``"displacement"``, ``displacement_std`` is).
    initial_velocity_std : float
        Initial standard deviation of the velocity (m/s), in (0, 100].  Default 3 m/s, a hull
        in a rough sea: the integrated velocity starts at 0 while the hull's is not, and with
        1 m/s the filter blamed the difference on the tilt (a Beaufort 8 run was still 1 deg
        off after 100 s).
    velocity_time : float
        T_v, its correlation time (s), in (0, 1e4].
    velocity_leak : float
        tau_v, time constant of the leak on the integrated velocity (s), in (0, 1e6].
    mag_std : float
        Standard deviation of the tilt-compensated magnetometer yaw (rad), in (0, pi], its tilt
        share apart (that follows from P: module docstring, *Heading*).
    mag_declination : float
        Local declination (rad), in [-pi, pi].
    mag_norm_tol : float
        Relative departure of the field magnitude from its reference beyond which a sample is skipped, in
        (0, 10].
    mag_reference_s : float
        Seconds at the start whose median field magnitude is the reference, in (0, 1e4].
    mag_tilt_std : float
        Roll and pitch standard deviation (rad), in (0, pi], below which the heading updates
        begin (module docstring, *Heading*); default 1 deg, a heading error of 1.7 deg from
        the tilt at an inclination of 60 deg, less than ``mag_std``.
    velocity_rate : float
        Rate of the zero-mean-velocity update (Hz), in (0, 1e4]; it is applied at the first
        sample and then whenever 1/velocity_rate s have passed, with the equivalent-white
        variance of that rate (the information is at low frequency, so a few updates per
        second lose nothing and cost a tenth of updating at every sample).
    velocity_adapt : bool
        Take the velocity error's level from the data (module docstring, *The level of the
        velocity error*) instead of from ``velocity_std`` and ``velocity_time``.
    velocity_gain : float
        c of that rule, in (0, 1e3].
    adapt_time : float
        Time constant (s) of its running averages, in (0, 1e5].
    adapt_prior_s : float
        Seconds of data the initial values of those averages count for, in (0, 1e5]: until
        ``adapt_time`` has passed the averages are cumulative means, so the level is the
        data's own after the first seconds.
    gyro_scale_noise : float
        s_g, the density (1/sqrt(Hz)) of the gyro error that grows with the rate (scale factor,
        misalignment, g-sensitivity), in [0, 1]: attitude process noise of density s_g
        times the rate (module docstring, *Gyro errors*).
    rest_detect : bool
        Detect rest and then use the zero-velocity and zero-rate updates (module docstring,
        *Rest*).
    rest_filter_tau : float
        Time constant (s) of the low-pass of gyro and accelerometer the rest test looks at, in (0, 100].
    rest_gyro_th, rest_accel_th : float
        Largest change of the low-passed gyro (rad/s), in (0, 1], and accelerometer (m/s^2),
        in (0, 10], per axis since the current quiet stretch began.
    rest_time : float
        Seconds a stretch must stay quiet to count as rest, in (0, 100]; default 5 s, half a
        wave period of 10 s (module docstring, *Rest*).
    zupt_std : float
        Standard deviation of the zero-velocity measurement at rest (m/s), in (0, 10].
    zero_mean : {"velocity", "displacement"}
        What the acceleration model holds at zero on average: the centre of rotation's
        velocity (the default) or its displacement, with three more error states (module
        docstring, *A zero-mean displacement*; :meth:`displacement_model`).
    displacement_gain : float
        c of the displacement rule, in (0, 1e3].
    displacement_leak : float
        Time constant (s) of the leak on the integrated displacement, in (0, 1e6].
    displacement_std : float
        RMS displacement of the centre of rotation (m), in (0, 1e3]; default 3 m.  With
        ``zero_mean="displacement"`` it is the initial displacement's standard deviation, the
        fixed level (``velocity_adapt=False``) and the start value of the adapted one, and it
        scales the wave states' initial covariance.
    gyro_scale_knee : float
        Rate (rad/s), in [0, 10], below which the rate-proportional gyro error is zero; above
        it the density is s_g times the excess.
    displacement_spectrum : {"white", "wave"}
        With ``zero_mean="displacement"``: the horizontal displacement is a white error of level
        c <x_h^2> T_p (``"white"``, the default), or the state of a second-order wave resonator
        at the data's period and level, with four more error states (``"wave"``; module
        docstring, *A wave-motion model of the displacement*; :meth:`wave_model`).
    wave_damping : float
        zeta, the resonator's damping ratio, in (0, 2].
    wave_residual_gain : float
        c_e of the white residual between the integrated displacement and the resonator,
        level c_e <x_h^2> T_p (m^2 s), in (0, 1e3].
    stat_highpass : float
        With ``zero_mean="displacement"``: time constant (s) of the two first-order high-passes
        through which the displacement and the centre velocity go before their running
        statistics are taken (then <x_h^2> is their mean square and T_p = 2 pi
        sqrt(<x_h^2>/<v_h^2>)), in [0, 1e3]; 0 takes them from the raw displacement and its
        zero crossings.  Only with ``velocity_adapt``.
    bias_attitude_tau : float
        Time constant (s), in [0, 1e4], of the running mean of the attitude matrix that the gyro
        bias columns of F use (attitude rows, and the displacement rows' lever-arm term) in place
        of the current one; 0 uses the current one.  Module docstring, *Bias at the mean
        attitude*.  The running mean's weight per sample is set from the first sample
        interval, so with non-uniform times (a log with gaps) it is a time constant in
        samples, not seconds.  With ``bias_upright`` the mean is not used.
    hull_switch : bool
        Decide from the data whether the record is a hull's, and if so output the hull model
        (:meth:`hull_config`) after the first ``hull_window`` seconds, once its tilt has
        agreed with the general model's for ``hull_settle`` seconds
        (:mod:`shipekf.filters.motion_profile`); False keeps the model these fields describe
        throughout.  Needs the general model (``zero_mean="velocity"``, ``velocity_adapt``),
        ``rest_detect``, and a ``hull_window`` of at least twice ``rest_time``.  On a record that passes the test, the fields :meth:`hull_config`
        sets are the hull model's whatever this config says, and ``velocity_gain`` and
        ``velocity_std`` act only on the window.
    hull_window : float
        Seconds at the start the hull test reads, in (0, 1e4]; a record whose span is no longer
        than that keeps the general model.
    hull_settle : float or None
        Seconds, in [0, 1e4], for which the hull model's tilt must have agreed with the general
        model's (their difference within the hull model's own tilt covariance,
        :data:`shipekf.filters.motion_profile.SETTLE_LEVEL`) before the output switches, at the
        end of the window or later; None switches at the end of the window whatever the two
        say.  A record on which they never agree that long keeps the general model.  Default
        5 s, chosen on development records (:mod:`shipekf.filters.motion_profile`).
    hull_rate_limit : float
        99th percentile of the gyro's magnitude (rad/s) below which the window may be a hull's,
        in (0, 10]; default 30 deg/s.
    hull_tilt_limit : float
        Largest tilt of the general model's estimate (rad) over the window's second half below
        which it may be a hull's, in (0, pi/2]; default 30 deg.
    bias_upright : bool
        With ``bias_attitude_tau`` > 0: the mean attitude of the bias columns is the current
        heading alone (the hull upright on average), so that no tilt information goes to the
        bias about the vertical (module docstring, *Bias at the mean attitude*); the running
        mean is then not used, and ``bias_attitude_tau`` only switches the columns on.  The
        heading is the ZYX yaw of the estimate, which is undefined at pitch +-90 deg: this
        variant, unlike the general model, is for a hull, not for a sensor that may point
        straight up (the hull switch uses it only on a record that stays within 30 deg of
        upright over its window).
    """

    lever_arm: tuple = (0.0, 0.0, 0.0)
    gyro_noise_density: float = si("gyro_noise_density")
    gyro_bias_walk: float = si("gyro_bias_stability") / math.sqrt(3600.0)
    accel_noise_density: float = si("accel_noise_density")
    gyro_bias_std: float = 0.2 * DEG
    tilt_std: float = 20.0 * DEG
    yaw_std: float = math.pi
    velocity_std: float = 1.0
    initial_velocity_std: float = 3.0
    velocity_time: float = 2.0
    velocity_leak: float = 60.0
    mag_std: float = 2.0 * DEG
    mag_declination: float = 0.0
    mag_norm_tol: float = 0.1
    mag_reference_s: float = 5.0
    mag_tilt_std: float = 1.0 * DEG
    velocity_rate: float = 10.0
    velocity_adapt: bool = True
    velocity_gain: float = 1.0
    adapt_time: float = 60.0
    gyro_scale_noise: float = 0.017
    rest_detect: bool = True
    rest_filter_tau: float = 0.5
    rest_gyro_th: float = 0.1 * DEG
    rest_accel_th: float = 0.02
    rest_time: float = 5.0
    zupt_std: float = 0.001
    adapt_prior_s: float = 1.0
    zero_mean: str = "velocity"
    displacement_gain: float = 3.0
    displacement_leak: float = 20.0
    displacement_std: float = 3.0
    gyro_scale_knee: float = 0.0
    displacement_spectrum: str = "white"
    wave_damping: float = 0.1
    wave_residual_gain: float = 0.5
    stat_highpass: float = 0.0
    bias_attitude_tau: float = 0.0
    bias_upright: bool = False
    hull_switch: bool = True
    hull_window: float = 20.0
    hull_settle: float | None = 5.0
    hull_rate_limit: float = 30.0 * DEG
    hull_tilt_limit: float = 30.0 * DEG

    def __post_init__(self):
        object.__setattr__(self, "lever_arm", check_vector("mekf.lever_arm", self.lever_arm, 3, -200.0, 200.0))
        ranges = {"gyro_noise_density": (0.0, 0.1, False), "gyro_bias_walk": (0.0, 0.1, False),
                  "accel_noise_density": (0.0, 1.0, False), "gyro_bias_std": (0.0, 0.2, True),
                  "tilt_std": (0.0, math.pi, True), "yaw_std": (0.0, math.pi, True),
                  "velocity_std": (0.0, 100.0, True), "initial_velocity_std": (0.0, 100.0, True), "velocity_time": (0.0, 1e4, True),
                  "velocity_leak": (0.0, 1e6, True), "mag_std": (0.0, math.pi, True),
                  "mag_declination": (-math.pi, math.pi, False), "mag_norm_tol": (0.0, 10.0, True),
                  "mag_reference_s": (0.0, 1e4, True), "mag_tilt_std": (0.0, math.pi, True), "velocity_rate": (0.0, 1e4, True),
                  "velocity_gain": (0.0, 1e3, True), "adapt_time": (0.0, 1e5, True),
                  "gyro_scale_noise": (0.0, 1.0, False), "rest_filter_tau": (0.0, 100.0, True),
                  "rest_gyro_th": (0.0, 1.0, True), "rest_accel_th": (0.0, 10.0, True),
                  "rest_time": (0.0, 100.0, True), "zupt_std": (0.0, 10.0, True),
                  "adapt_prior_s": (0.0, 1e5, True), "displacement_gain": (0.0, 1e3, True),
                  "displacement_leak": (0.0, 1e6, True), "displacement_std": (0.0, 1e3, True),
                  "gyro_scale_knee": (0.0, 10.0, False), "wave_damping": (0.0, 2.0, True),
                  "wave_residual_gain": (0.0, 1e3, True), "stat_highpass": (0.0, 1e3, False),
                  "bias_attitude_tau": (0.0, 1e4, False), "hull_window": (0.0, 1e4, True),
                  "hull_rate_limit": (0.0, 10.0, True), "hull_tilt_limit": (0.0, 0.5 * math.pi, True)}
        if self.zero_mean not in ZERO_MEAN:
            raise ValueError(f"mekf.zero_mean = {self.zero_mean!r} must be one of {', '.join(ZERO_MEAN)}")
        if self.displacement_spectrum not in DISPLACEMENT_SPECTRA:
            raise ValueError(f"mekf.displacement_spectrum = {self.displacement_spectrum!r} must be one of "
                             f"{', '.join(DISPLACEMENT_SPECTRA)}")
        for flag in ("velocity_adapt", "rest_detect", "bias_upright", "hull_switch"):
            if not isinstance(getattr(self, flag), (bool, np.bool_)):
                raise ValueError(f"mekf.{flag} = {getattr(self, flag)!r} must be True or False")
        if self.hull_settle is not None:
            try:
                object.__setattr__(self, "hull_settle", check_range("mekf.hull_settle", self.hull_settle, 0.0, 1e4))
            except ValueError as err:
                raise ValueError(f"{err} or None (switch at the end of the window)") from None
        for name, (lo, hi, lo_open) in ranges.items():
            object.__setattr__(self, name, check_range(f"mekf.{name}", getattr(self, name), lo, hi,
                                                       lo_open=lo_open))
        if self.displacement_spectrum == "wave" and (self.zero_mean != "displacement" or not self.velocity_adapt):
            raise ValueError(f"mekf.displacement_spectrum = 'wave' needs zero_mean = 'displacement' and "
                             f"velocity_adapt = True (the resonator's period and level come from the data); "
                             f"got zero_mean = {self.zero_mean!r}, velocity_adapt = {self.velocity_adapt!r}")
        if self.bias_upright and not self.bias_attitude_tau > 0.0:
            raise ValueError(f"mekf.bias_upright = True needs bias_attitude_tau > 0, got {self.bias_attitude_tau!r}")
        if self.hull_switch:
            self._check_switch()

    def _check_switch(self) -> None:
        """What ``hull_switch`` needs of the other fields, each a one-line ValueError."""
        off = "pass hull_switch=False to run this model throughout"
        if self.zero_mean != "velocity":
            raise ValueError(f"mekf.hull_switch = True needs zero_mean = 'velocity' (it switches from the general "
                             f"model to the hull model); got zero_mean = {self.zero_mean!r}: {off}")
        if not self.velocity_adapt:
            raise ValueError(f"mekf.hull_switch = True needs velocity_adapt = True (the hull model takes its period "
                             f"and level from the data); got velocity_adapt = False: {off}")
        if not self.rest_detect:
            raise ValueError(f"mekf.hull_switch = True needs rest_detect = True (the hull test reads the rest "
                             f"flags); got rest_detect = False: {off}")
        if self.hull_window < 2.0 * self.rest_time:
            raise ValueError(f"mekf.hull_window = {self.hull_window!r} s must be at least twice rest_time = "
                             f"{self.rest_time!r} s (that is, rest_time <= {0.5 * self.hull_window:g} s with this "
                             f"window), so that a sensor at rest shows as rest within the window; or {off}")

    @classmethod
    def from_spec(cls, spec, **changes) -> "MekfConfig":
        """The noise figures of a :class:`shipekf.SensorSpec` (its datasheet values), plus
        ``changes``."""
        return cls(gyro_noise_density=spec.gyro_noise_density, gyro_bias_walk=spec.gyro_bias_walk,
                   accel_noise_density=spec.accel_noise_density, **changes)

    @classmethod
    def displacement_model(cls, **changes) -> "MekfConfig":
        """A zero-mean displacement (module docstring, *A zero-mean displacement*), a 30 s
        velocity leak and no rate-proportional gyro error below 0.2 rad/s, plus ``changes``: the
        step from the general model to :meth:`wave_model`, which builds on it.  The book no longer
        scores it (its tilt NEES per degree of freedom was 0.82 on an earlier set of hull test
        runs, with the period estimator of that time)."""
        return cls(**{"zero_mean": "displacement", "velocity_leak": 30.0, "gyro_scale_knee": 0.2,
                      "hull_switch": False, **changes})

    @classmethod
    def wave_model(cls, **changes) -> "MekfConfig":
        """:meth:`displacement_model` with the wave resonator for the horizontal displacement
        (``displacement_spectrum="wave"``, damping 0.1, residual gain 0.5), its statistics
        taken after two first-order 5 s high-passes, the bias columns at the current heading with the hull
        upright (``bias_upright``), and velocity and displacement leaks of 60 s and 40 s, plus
        ``changes`` (module docstring, *A wave-motion model of the displacement* and *Bias at
        the mean attitude*).  The residual gain is the floor of the grid the book tunes it on
        (``shipekf.study.realmotion.FILTERS``, 0.5-2, the lowest mean score on the training
        runs, which picks the floor): below it, on the development seeds
        (``shipekf.study.realmotion.DEV_SEEDS``), the Beaufort 4 runs went over-confident (tilt
        NEES 2-4 per degree of freedom), which one training run per case does not show.  The
        rest was chosen on those development seeds.  With a magnetometer its heading update is
        the default's consider update (module docstring, *Heading*): on the development hulls
        there its yaw NEES averaged 0.55 and 0.64 on two sets of 24 runs, and its yaw RMSE
        0.035 and 0.039 deg."""
        return cls(**{**_HULL_MODEL, **changes})

    def hull_config(self) -> "MekfConfig":
        """The model ``hull_switch`` switches to: this config with the fields that make
        :meth:`wave_model` (``zero_mean``, ``displacement_spectrum``, ``wave_damping``,
        ``stat_highpass``, ``bias_attitude_tau``, ``bias_upright``, ``gyro_scale_knee`` and the
        two leaks) set to its values and ``hull_switch`` off; the sensor, mounting, start,
        magnetometer and rest fields, and ``wave_residual_gain``, are this config's."""
        return replace(self, **_HULL_MODEL)

    def replace(self, **changes) -> "MekfConfig":
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class MekfEstimate(Estimate):
    """The :class:`~shipekf.filters.estimate.Estimate` of :func:`run_mekf`.

    ``P`` (N, 6, 6) is the covariance of the attitude error (earth-frame rotation vector,
    rad) and the gyro-bias error (rad/s): the first six error states; ``std`` follows from it.

    Attributes
    ----------
    quat : ndarray, shape (N, 4)
        ``[w, x, y, z]``, body to earth.
    velocity : ndarray, shape (N, 3)
        The integrated, leaky earth-frame velocity of the sensor (m/s).
    displacement : ndarray, shape (N, 3), or None
        With ``zero_mean="displacement"``: the integrated, leaky earth-frame displacement of
        the centre of rotation (m); None otherwise.
    mag_used : ndarray of bool, shape (N,), or None
        Samples whose magnetometer yaw updated the filter (None without a magnetometer).
    rest : ndarray of bool, shape (N,)
        Samples the rest test called rest (module docstring, *Rest*).
    profile : {"general", "hull", "displacement"}
        The model of the output (from ``switch_index`` on, when there is one): ``"hull"`` for the
        wave model (:meth:`MekfConfig.hull_config`, :meth:`MekfConfig.wave_model`),
        ``"displacement"`` for :meth:`MekfConfig.displacement_model`, ``"general"`` for the
        zero-mean velocity, which is also the model before ``switch_index``.
    switch_index : int or None
        First sample of the hull model's output (the first after the hull window, or later with
        ``hull_settle``), or None when the output is one model's throughout.
    hull_test : shipekf.filters.motion_profile.HullTest or None
        What the hull test read (:func:`shipekf.filters.motion_profile.hull_test`); None
        without ``hull_switch`` or for a record no longer than the window.
    """

    quat: np.ndarray | None = None
    velocity: np.ndarray | None = None
    displacement: np.ndarray | None = None
    mag_used: np.ndarray | None = None
    rest: np.ndarray | None = None
    profile: str = "general"
    switch_index: int | None = None
    hull_test: HullTest | None = None


# ------------------------------------------------------------------------------ rotations
@njit(cache=True, error_model="numpy")
def _skew(v, out):
    out[0, 0] = 0.0
    out[0, 1] = -v[2]
    out[0, 2] = v[1]
    out[1, 0] = v[2]
    out[1, 1] = 0.0
    out[1, 2] = -v[0]
    out[2, 0] = -v[1]
    out[2, 1] = v[0]
    out[2, 2] = 0.0


@njit(cache=True, error_model="numpy")
def _qexp(phi):
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    out = np.empty(4)
    if a < 1e-8:
        out[0] = 1.0 - 0.125 * a * a
        s = 0.5
    else:
        out[0] = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    out[1] = s * phi[0]
    out[2] = s * phi[1]
    out[3] = s * phi[2]
    return out


@njit(cache=True, error_model="numpy")
def _qmul(p, q):
    out = np.empty(4)
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3])
    return out / n


@njit(cache=True, error_model="numpy")
def _integrate(q, phi):
    """``q <- q (x) Exp(phi)`` in place: :func:`_qmul` of :func:`_qexp`, the same arithmetic
    without the two temporary arrays (this runs at every sample)."""
    a = math.sqrt(phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2])
    if a < 1e-8:
        ew = 1.0 - 0.125 * a * a
        s = 0.5
    else:
        ew = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    ex, ey, ez = s * phi[0], s * phi[1], s * phi[2]
    w = q[0] * ew - q[1] * ex - q[2] * ey - q[3] * ez
    x = q[0] * ex + q[1] * ew + q[2] * ez - q[3] * ey
    y = q[0] * ey - q[1] * ez + q[2] * ew + q[3] * ex
    z = q[0] * ez + q[1] * ey - q[2] * ex + q[3] * ew
    n = math.sqrt(w * w + x * x + y * y + z * z)
    q[0] = w / n
    q[1] = x / n
    q[2] = y / n
    q[3] = z / n


@njit(cache=True, error_model="numpy")
def _rot(q, R):
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True, error_model="numpy")
def _euler(q):
    """ZYX Euler angles of a unit quaternion (as shipekf.core.conventions.euler_from_quat)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    s = 2 * (w * y - z * x)
    pitch = math.asin(min(1.0, max(-1.0, s)))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


@njit(cache=True, error_model="numpy")
def _euler_rows(qs):
    """:func:`_euler` of every row of ``qs`` (N, 4) into (N, 3): the same formulas as
    :func:`shipekf.core.conventions.euler_from_quat`, without its temporary arrays (the rows
    are unit quaternions already)."""
    out = np.empty((qs.shape[0], 3))
    for k in range(qs.shape[0]):
        out[k, 0], out[k, 1], out[k, 2] = _euler(qs[k])
    return out


# ------------------------------------------------------------------------------ the model
@njit(cache=True, error_model="numpy")
def _jac_F(R, force, leak, F):
    """Continuous-time error dynamics F (9, 9) into ``F`` (module docstring)."""
    # only the entries below are ever non-zero: F must come in zeroed once (np.zeros)
    ax = R[0, 0] * force[0] + R[0, 1] * force[1] + R[0, 2] * force[2]      # R f, no BLAS call
    ay = R[1, 0] * force[0] + R[1, 1] * force[1] + R[1, 2] * force[2]
    az = R[2, 0] * force[0] + R[2, 1] * force[1] + R[2, 2] * force[2]
    for i in range(3):
        for j in range(3):
            F[i, 3 + j] = -R[i, j]
        F[6 + i, 6 + i] = -1.0 / leak
    # -[R f]x, without its yaw column (see "Heading" in the module docstring)
    F[6, 1] = az
    F[7, 0] = -az
    F[8, 0] = ay
    F[8, 1] = -ax


@njit(cache=True, error_model="numpy")
def _jac_F_displacement(R, force, leak, F, omega_hat, r, leak_p):
    """:func:`_jac_F` with the rows of the three displacement states, F (12, 12) (module
    docstring, *A zero-mean displacement*)."""
    _jac_F(R, force, leak, F)
    # displacement rows: the centre velocity's Jacobian
    w0 = omega_hat[1] * r[2] - omega_hat[2] * r[1]
    w1 = omega_hat[2] * r[0] - omega_hat[0] * r[2]
    w2 = omega_hat[0] * r[1] - omega_hat[1] * r[0]
    u0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2             # R (omega x r)
    u1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    u2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    F[9, 1], F[10, 0], F[11, 0], F[11, 1] = -u2, u2, -u1, u0   # [R(w x r)]x, no yaw column
    F[9, 0], F[10, 1] = 0.0, 0.0
    for i in range(3):                        # -R [r]x
        for j in range(3):
            F[9 + i, 3 + j] = R[i, (j + 2) % 3] * r[(j + 1) % 3] - R[i, (j + 1) % 3] * r[(j + 2) % 3]
        F[9 + i, 6 + i] = 1.0
        F[9 + i, 9 + i] = -1.0 / leak_p


@njit(cache=True, error_model="numpy")
def _jac_F_wave(F, omega0, zeta):
    r"""The rows of the wave-motion states (16 x 16 F): per horizontal axis a, the displacement
    :math:`x_a` and its rate :math:`u_a` of the resonator :math:`\ddot x + 2\zeta\omega_0\dot x
    + \omega_0^2 x = w` (module docstring, *A wave-motion model of the displacement*)."""
    for a in range(2):
        i = 12 + 2 * a
        F[i, i + 1] = 1.0
        F[i + 1, i] = -omega0 * omega0
        F[i + 1, i + 1] = -2.0 * zeta * omega0


@njit(cache=True, error_model="numpy")
def _jac_H(R, omega_hat, r, H):
    r"""Jacobian of the centre-of-rotation velocity into ``H`` (3, n >= 9: every column is zeroed,
    the first nine filled) (module docstring):
    attitude columns :math:`[R(\hat{\boldsymbol\omega}\times\mathbf r)]_\times` without the
    yaw column, bias columns :math:`-R[\mathbf r]_\times`, velocity columns :math:`I_3`
    (written out: no temporary arrays, no BLAS call)."""
    H[:, :] = 0.0
    w0 = omega_hat[1] * r[2] - omega_hat[2] * r[1]              # omega x r
    w1 = omega_hat[2] * r[0] - omega_hat[0] * r[2]
    w2 = omega_hat[0] * r[1] - omega_hat[1] * r[0]
    u0 = R[0, 0] * w0 + R[0, 1] * w1 + R[0, 2] * w2             # R (omega x r)
    u1 = R[1, 0] * w0 + R[1, 1] * w1 + R[1, 2] * w2
    u2 = R[2, 0] * w0 + R[2, 1] * w1 + R[2, 2] * w2
    H[0, 1], H[1, 0] = -u2, u2                                  # [u]x, no yaw column: see
    H[2, 0], H[2, 1] = -u1, u0                                  # "Heading" in the docstring
    for i in range(3):                                          # -R [r]x
        for j in range(3):
            H[i, 3 + j] = R[i, (j + 2) % 3] * r[(j + 1) % 3] - R[i, (j + 1) % 3] * r[(j + 2) % 3]
        H[i, 6 + i] = 1.0


@njit(cache=True, error_model="numpy")
def _propagate(P, F, h, q_white, A):
    """``P <- (I + h F) P (I + h F)^T + diag(q_white) h`` in place for 9, 12 or 16 error states
    (the displacement and wave rows too; ``A`` is work space), for both kernels.

    Written out for the sparsity of :func:`_jac_F` (attitude rows: bias columns only; velocity
    rows: roll/pitch columns and the diagonal; displacement rows: roll/pitch, bias, velocity
    and the diagonal; the wave rows couple only among themselves), about a tenth of the dense
    product's work and no BLAS calls: ``A`` row by row, then ``P``'s upper triangle column by
    column, so that each block of columns loads its row of F once and no inner loop branches.
    The two orders it replaced (row by row with blocks of columns here, and column by column
    for the default kernel's 9 states) gave the same numbers, to the bit, in about 1.6 and 1.5
    times the time; ``tests/test_mekf.py`` checks it against the dense product, and each
    entry's sum against plain Python."""
    n = P.shape[0]
    for i in range(3):                            # A = (I + h F) P
        f3, f4, f5 = F[i, 3], F[i, 4], F[i, 5]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f3 * P[3, j] + f4 * P[4, j] + f5 * P[5, j])
    for i in range(3, 6):
        for j in range(n):
            A[i, j] = P[i, j]
    for i in range(6, 9):
        f0, f1, fi = F[i, 0], F[i, 1], F[i, i]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f0 * P[0, j] + f1 * P[1, j] + fi * P[i, j])
    for i in range(9, min(n, 12)):                # displacement rows: roll/pitch, bias, velocity, own
        f0, f1, f3, f4, f5, fi = F[i, 0], F[i, 1], F[i, 3], F[i, 4], F[i, 5], F[i, i]
        for j in range(n):
            A[i, j] = P[i, j] + h * (f0 * P[0, j] + f1 * P[1, j] + f3 * P[3, j]
                                     + f4 * P[4, j] + f5 * P[5, j] + P[i - 3, j] + fi * P[i, j])
    for i in range(12, n, 2):                     # wave-motion rows: x' = u, u' = -w0^2 x - 2 z w0 u
        fx, fu = F[i + 1, i], F[i + 1, i + 1]
        for j in range(n):
            A[i, j] = P[i, j] + h * P[i + 1, j]
            A[i + 1, j] = P[i + 1, j] + h * (fx * P[i, j] + fu * P[i + 1, j])
    for j in range(3):                            # P = A (I + h F)^T: upper triangle by columns, mirrored
        f3, f4, f5 = F[j, 3], F[j, 4], F[j, 5]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 3] * f3 + A[i, 4] * f4 + A[i, 5] * f5)
            P[i, j] = v
            P[j, i] = v
    for j in range(3, 6):
        for i in range(j + 1):
            v = A[i, j] + 0.0                     # no F terms; + 0.0 as the sum it replaced
            P[i, j] = v
            P[j, i] = v
    for j in range(6, 9):
        f0, f1, fj = F[j, 0], F[j, 1], F[j, j]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 0] * f0 + A[i, 1] * f1 + A[i, j] * fj)
            P[i, j] = v
            P[j, i] = v
    for j in range(9, min(n, 12)):
        f0, f1, f3, f4, f5, fj = F[j, 0], F[j, 1], F[j, 3], F[j, 4], F[j, 5], F[j, j]
        for i in range(j + 1):
            v = A[i, j] + h * (A[i, 0] * f0 + A[i, 1] * f1 + A[i, 3] * f3 + A[i, 4] * f4
                               + A[i, 5] * f5 + A[i, j - 3] + A[i, j] * fj)
            P[i, j] = v
            P[j, i] = v
    for c in range(12, n, 2):
        fx, fu = F[c + 1, c], F[c + 1, c + 1]
        for i in range(c + 1):
            v = A[i, c] + h * A[i, c + 1]
            P[i, c] = v
            P[c, i] = v
        for i in range(c + 2):
            v = A[i, c + 1] + h * (fx * A[i, c] + fu * A[i, c + 1])
            P[i, c + 1] = v
            P[c + 1, i] = v
    for i in range(n):
        P[i, i] += q_white[i] * h


@njit(cache=True, error_model="numpy")
def _workspace(n):
    """Work space of :func:`_update` and :func:`_update_sparse` for ``n`` error states: P H^T,
    K, (I - K H) P H^T, K R (each (n, 3)), (I - K H) P (n, n); S, its Cholesky factor L, L^-1
    and S^-1 (each (3, 3)); the columns of H's non-zeros per row (3, n) and their counts (3,)."""
    return (np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, n)),
            np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)),
            np.zeros((3, n), dtype=np.int64), np.zeros(3, dtype=np.int64))


@njit(cache=True, error_model="numpy")
def _gain(U, S, Rm, n, m, W):
    """K = U S^-1, through the Cholesky factor of S (m, m), and K R, into ``W``: the part
    :func:`_update` and :func:`_update_sparse` share."""
    K, KR, L, Z, Si = W[1], W[3], W[6], W[7], W[8]
    for a in range(m):                            # S = L L^T (Cholesky)
        for c in range(a + 1):
            s = S[a, c]
            for l in range(c):
                s -= L[a, l] * L[c, l]
            L[a, c] = math.sqrt(s) if a == c else s / L[c, c]
    for c in range(m):                            # Z = L^-1 (lower triangular)
        Z[c, c] = 1.0 / L[c, c]
        for a in range(c + 1, m):
            s = 0.0
            for l in range(c, a):
                s -= L[a, l] * Z[l, c]
            Z[a, c] = s / L[a, a]
    for a in range(m):                            # S^-1 = Z^T Z
        for c in range(a, m):
            s = 0.0
            for l in range(c, m):
                s += Z[l, a] * Z[l, c]
            Si[a, c] = s
            Si[c, a] = s
    _times(U, Si, K, n, m, m)                     # K = U S^-1
    _times(K, Rm, KR, n, m, m)                    # K R


@njit(cache=True, error_model="numpy")
def _times(A, C, out, n, k, m):
    """``out[:n, :m] = A[:n, :k] C[:k, :m]``, each sum in order, without a BLAS call."""
    if k == 3 and m == 3:                         # the kernels' case: the same sums, unrolled
        c00, c01, c02, c10, c11, c12 = C[0, 0], C[0, 1], C[0, 2], C[1, 0], C[1, 1], C[1, 2]
        c20, c21, c22 = C[2, 0], C[2, 1], C[2, 2]
        for i in range(n):
            a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
            out[i, 0] = 0.0 + a0 * c00 + a1 * c10 + a2 * c20
            out[i, 1] = 0.0 + a0 * c01 + a1 * c11 + a2 * c21
            out[i, 2] = 0.0 + a0 * c02 + a1 * c12 + a2 * c22
        return
    for i in range(n):
        for a in range(m):
            s = 0.0
            for c in range(k):
                s += A[i, c] * C[c, a]
            out[i, a] = s


@njit(cache=True, error_model="numpy")
def _joseph_tail(P, K, U, KR, G, n, m):
    r"""The last step of :func:`_update` and :func:`_update_sparse`, in place:
    :math:`P \leftarrow B - GK^T + (KR)K^T` on the upper triangle, mirrored, with
    :math:`B = P - KU^T` formed entry by entry as it is used (P is read at ``[i, j]``, j >= i,
    before it is written)."""
    if m == 3:                                    # every update of the kernels: the same sums, unrolled
        for i in range(n):
            k0, k1, k2 = K[i, 0], K[i, 1], K[i, 2]
            d0, d1, d2 = KR[i, 0] - G[i, 0], KR[i, 1] - G[i, 1], KR[i, 2] - G[i, 2]
            for j in range(i, n):
                s = P[i, j] - k0 * U[j, 0] - k1 * U[j, 1] - k2 * U[j, 2] + d0 * K[j, 0] + d1 * K[j, 1] + d2 * K[j, 2]
                P[i, j] = s
                P[j, i] = s
        return
    for i in range(n):
        for j in range(i, n):
            s = P[i, j]
            for a in range(m):
                s -= K[i, a] * U[j, a]
            for a in range(m):
                s += (KR[i, a] - G[i, a]) * K[j, a]
            P[i, j] = s
            P[j, i] = s


@njit(cache=True, error_model="numpy")
def _update(P, dx, H, Rm, y, W):
    """Joseph-form update of the error state ``dx`` (n,) and ``P`` (n, n) in place, for
    ``m <= 3`` measurements; returns the innovation covariance S (m, m), a view into the work
    space ``W`` (:func:`_workspace`), valid until the next update.

    With :math:`U = P H^T`, :math:`S = H U + R = L L^T` and :math:`K = U S^{-1}`, the Joseph
    form :math:`(I - KH) P (I - KH)^T + K R K^T` is evaluated as :math:`B = P - K U^T`
    (that is :math:`(I - KH)P`, P being symmetric), then :math:`B - (B H^T) K^T + (KR) K^T`,
    upper triangle mirrored: O(n^2 m) operations, no allocation and no BLAS call."""
    n, m = dx.shape[0], y.shape[0]
    U, K, G, KR, B, S = W[0], W[1], W[2], W[3], W[4], W[5]
    _times(P, H.T, U, n, n, m)                    # U = P H^T
    for a in range(m):                            # S = H U + R
        for c in range(m):
            s = Rm[a, c]
            for l in range(n):
                s += H[a, l] * U[l, c]
            S[a, c] = s
    _gain(U, S, Rm, n, m, W)
    for a in range(m):                            # dx += K (y - H dx)
        r = y[a]
        for l in range(n):
            r -= H[a, l] * dx[l]
        G[0, a] = r
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * G[0, a]
    for i in range(n):                            # B = P - K U^T
        k0, k1, k2 = K[i, 0], K[i, min(1, m - 1)], K[i, min(2, m - 1)]
        for j in range(n):
            if m == 3:                            # the kernels' case: the same sum, unrolled
                B[i, j] = P[i, j] - k0 * U[j, 0] - k1 * U[j, 1] - k2 * U[j, 2]
            else:
                s = P[i, j]
                for a in range(m):
                    s -= K[i, a] * U[j, a]
                B[i, j] = s
    _times(B, H.T, G, n, n, m)                    # G = B H^T
    _joseph_tail(P, K, U, KR, G, n, m)
    return S[:m, :m]


@njit(cache=True, error_model="numpy")
def _update_sparse(P, dx, H, Rm, y, W):
    """:func:`_update` for an ``H`` that is mostly zeros (the displacement's and the rest's
    pseudo-measurements, a few ones per row): the products with H run over its non-zeros only,
    and B is formed only where it is used (at H's columns for :math:`BH^T`, and on the upper
    triangle).  Each sum runs in the order of :func:`_update`'s, without its zero terms, so
    for a finite P the result is the same to the bit (``tests/test_mekf.py``; a non-finite P,
    a run already lost, no longer spreads to every entry); for an H with few zeros it is the
    slower of the two."""
    n, m = dx.shape[0], y.shape[0]
    U, K, G, KR, S, nz, cnt = W[0], W[1], W[2], W[3], W[5], W[9], W[10]
    for a in range(m):                            # the non-zeros of each row of H
        c = 0
        for l in range(n):
            if H[a, l] != 0.0:
                nz[a, c] = l
                c += 1
        cnt[a] = c
    for i in range(n):                            # U = P H^T
        for a in range(m):
            s = 0.0
            for e in range(cnt[a]):
                l = nz[a, e]
                s += P[i, l] * H[a, l]
            U[i, a] = s
    for a in range(m):                            # S = H U + R
        for c in range(m):
            s = Rm[a, c]
            for e in range(cnt[a]):
                l = nz[a, e]
                s += H[a, l] * U[l, c]
            S[a, c] = s
    _gain(U, S, Rm, n, m, W)
    for a in range(m):                            # dx += K (y - H dx)
        r = y[a]
        for e in range(cnt[a]):
            l = nz[a, e]
            r -= H[a, l] * dx[l]
        G[0, a] = r
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * G[0, a]
    for i in range(n):                            # G = B H^T (B at H's columns)
        k0, k1, k2 = K[i, 0], K[i, min(1, m - 1)], K[i, min(2, m - 1)]
        for a in range(m):
            s = 0.0
            for e in range(cnt[a]):
                l = nz[a, e]
                if m == 3:                        # the kernels' case: the same sum, unrolled
                    bl = P[i, l] - k0 * U[l, 0] - k1 * U[l, 1] - k2 * U[l, 2]
                else:
                    bl = P[i, l]
                    for c in range(m):
                        bl -= K[i, c] * U[l, c]
                s += bl * H[a, l]
            G[i, a] = s
    _joseph_tail(P, K, U, KR, G, n, m)
    return S[:m, :m]


@njit(cache=True, error_model="numpy")
def _reset(q, b, v, p, dx):
    """Fold ``dx`` into the nominal state (P is kept: module docstring); returns q."""
    q = _qmul(_qexp(dx[0:3]), q)
    for i in range(3):
        b[i] += dx[3 + i]
        v[i] += dx[6 + i]
    for i in range(dx.shape[0] - N_ERR):
        p[i] += dx[N_ERR + i]
    dx[:] = 0.0
    return q


@njit(cache=True, error_model="numpy")
def _centre(R, v, w, r, out):
    """``out = v - R (w x r)``: the earth-frame velocity of the centre of rotation (m/s), from
    the sensor's velocity ``v``, the rate ``w`` and the lever arm ``r`` (no temporary arrays)."""
    c0 = w[1] * r[2] - w[2] * r[1]
    c1 = w[2] * r[0] - w[0] * r[2]
    c2 = w[0] * r[1] - w[1] * r[0]
    for i in range(3):
        out[i] = v[i] - (R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2)


@njit(cache=True, error_model="numpy")
def _mag_yaw(q, mk, decl, R, Hm, yy):
    r"""The tilt-compensated magnetometer yaw's innovation into ``yy[0]`` (rad, wrapped) and its
    Jacobian with respect to the attitude error into ``Hm[0, :3]`` (module docstring,
    *Heading*): :math:`[-m_x m_z, -m_y m_z, m_x^2 + m_y^2] / (m_x^2 + m_y^2)` of the field
    :math:`\hat R\tilde{\mathbf m}` in the estimated earth frame.  False (nothing written to
    ``yy``) when the field is too close to the vertical for a heading; ``R`` is work space."""
    _rot(q, R)
    e0 = R[0, 0] * mk[0] + R[0, 1] * mk[1] + R[0, 2] * mk[2]
    e1 = R[1, 0] * mk[0] + R[1, 1] * mk[1] + R[1, 2] * mk[2]
    e2 = R[2, 0] * mk[0] + R[2, 1] * mk[1] + R[2, 2] * mk[2]
    sh = e0 * e0 + e1 * e1
    if sh <= 1e-6 * (sh + e2 * e2):               # within 0.06 deg of the vertical
        return False
    Hm[0, 0] = -e0 * e2 / sh
    Hm[0, 1] = -e1 * e2 / sh
    Hm[0, 2] = 1.0
    roll, pitch, yaw = _euler(q)
    sr, cr, sp, cp = math.sin(roll), math.cos(roll), math.sin(pitch), math.cos(pitch)
    hx = cp * mk[0] + sp * (sr * mk[1] + cr * mk[2])
    hy = cr * mk[1] - sr * mk[2]
    z = math.atan2(hx, hy) - decl
    yy[0] = (z - yaw + math.pi) % (2 * math.pi) - math.pi
    return True


@njit(cache=True, error_model="numpy")
def _update_heading(P, dx, H, r, y, gate, U, K, R):
    r"""The magnetometer's heading update (module docstring, *Heading*): a consider update
    that corrects only the yaw error :math:`\delta\theta_z` and the gyro bias along the body
    vertical :math:`\mathbf g = R^T\mathbf e_z` (the last row of ``R``, the attitude's rotation
    matrix, body to earth), with the full Jacobian ``H`` (1, n) of :func:`_mag_yaw`, zero
    beyond its first three columns:
    :math:`\mathbf u = PH^T`, :math:`S = H\mathbf u + r`, :math:`K_{\theta_z} = u_{\theta_z}/S`,
    :math:`K_b = \mathbf g(\mathbf g^T\mathbf u_b)/S`, zero elsewhere, and the Joseph form
    :math:`P \leftarrow P - K\mathbf u^T - \mathbf uK^T + S\,KK^T`.  Nothing is done, and
    False returned, when :math:`y^2/S` exceeds ``gate``; ``U`` and ``K`` are work space (n,)."""
    n = dx.shape[0]
    for i in range(n):                            # U = P H^T
        U[i] = P[i, 0] * H[0, 0] + P[i, 1] * H[0, 1] + P[i, 2] * H[0, 2]
    s = r + H[0, 0] * U[0] + H[0, 1] * U[1] + H[0, 2] * U[2]
    if not s > 0.0 or y * y / s > gate:          # (s <= 0 only if P has lost its definiteness)
        return False
    for i in range(n):
        K[i] = 0.0
    K[2] = U[2] / s
    gu = (R[2, 0] * U[3] + R[2, 1] * U[4] + R[2, 2] * U[5]) / s    # the bias along the vertical only
    for i in range(3):
        K[3 + i] = R[2, i] * gu
    for i in range(n):
        dx[i] += K[i] * y
    for i in range(n):                            # Joseph form with the full H: P - K U^T - U K^T + s K K^T
        for j in range(i, n):
            v = P[i, j] - K[i] * U[j] - U[i] * K[j] + s * K[i] * K[j]
            P[i, j] = v
            P[j, i] = v
    return True


@njit(cache=True, error_model="numpy")
def _period_step(z0, z1, tk, a, zc, tp):
    """One step of the running period estimate (module docstring, *The level of the velocity
    error*) from the horizontal vector ``(z0, z1)`` at time ``tk``, with the running mean's
    weight ``a``; returns the new period (s).

    The zero crossings are those of the vector's projection on the principal axis of its
    running 2 x 2 second moment (``zc[0:3]``, with the axis ``zc[3:5]``, kept from turning its
    sign between steps, and the last sign and crossing time ``zc[5:7]``), so that the period
    does not depend on the heading of the earth frame (module docstring, *The level of the
    velocity error*)."""
    zc[0] += a * (z0 * z0 - zc[0])
    zc[1] += a * (z1 * z1 - zc[1])
    zc[2] += a * (z0 * z1 - zc[2])
    th = 0.5 * math.atan2(2.0 * zc[2], zc[0] - zc[1])
    ex, ey = math.cos(th), math.sin(th)
    if ex * zc[3] + ey * zc[4] < 0.0:
        ex, ey = -ex, -ey
    zc[3], zc[4] = ex, ey
    sgn = 1.0 if ex * z0 + ey * z1 >= 0.0 else -1.0
    if zc[5] != 0.0 and sgn != zc[5]:
        if not math.isnan(zc[6]):
            tp += a * (min(60.0, max(0.2, 2.0 * (tk - zc[6]))) - tp)
        zc[6] = tk
    zc[5] = sgn
    return tp


@njit(cache=True, error_model="numpy")
def _period_state(ms0):
    """The state ``zc`` (7,) of :func:`_period_step` at the start: second moment ``ms0`` per
    axis, axis east, no sign and no crossing yet."""
    return np.array([ms0, ms0, 0.0, 1.0, 0.0, 0.0, np.nan])


@njit(cache=True, error_model="numpy")
def _kernel(t, gyro, accel, mag, use_mag, r, q0, P0, q_white, leak, rv, vel_dt, mag_var, decl, mag_tol,
            m_ref, mag_tilt_var, mag_gate, adapt, gain, adapt_time, ms0, prior_n, scale_q, rest_par):
    n = t.shape[0]
    rest_on, rest_tau, rest_thg, rest_tha, rest_min = rest_par[0] > 0.0, rest_par[1], rest_par[2], rest_par[3], rest_par[4]
    Rz = np.eye(3) * rest_par[5]
    Rb = np.eye(3) * rest_par[6]
    Hz = np.zeros((3, N_ERR))
    Hb = np.zeros((3, N_ERR))
    for i in range(3):
        Hz[i, 6 + i] = 1.0
        Hb[i, 3 + i] = 1.0
    lpg = gyro[0].copy()
    lpa = accel[0].copy()
    ang = lpg.copy()
    ana = lpa.copy()
    rest_since = t[0]
    rests = np.zeros(n, dtype=np.bool_)
    qs = np.empty((n, 4))
    bs = np.zeros((n, 3))
    vs = np.zeros((n, 3))
    Ps = np.empty((n, 6, 6))
    ys = np.full((n, 3), np.nan)
    Ss = np.full((n, 3, 3), np.nan)
    used = np.zeros(n, dtype=np.bool_)
    q = q0.copy()
    b = np.zeros(3)
    v = np.zeros(3)
    p = np.zeros(0)                               # no displacement states here
    P = P0.copy()
    dx = np.zeros(N_ERR)
    W = _workspace(N_ERR)
    R = np.empty((3, 3))
    F = np.zeros((N_ERR, N_ERR))
    A = np.empty((N_ERR, N_ERR))
    phi = np.empty(3)
    w_now = np.empty(3)
    y = np.empty(3)
    H = np.empty((3, N_ERR))
    Hm = np.zeros((1, N_ERR))
    Hm[0, 2] = 1.0
    Rv = np.eye(3) * rv
    yy = np.empty(1)
    mag_on = False
    gz = np.array([0.0, 0.0, -G])
    qs[0] = q
    Ps[0] = P[:6, :6]
    t_vel = t[0]
    ms = ms0                                      # running per-axis mean square of the horizontal v_c
    tp = 5.0                                      # running period estimate (s)
    zc = _period_state(ms0)                       # the period's zero-crossing state
    rv_k = rv
    n_upd = 0
    last_h, decay, al = -1.0, 1.0, 0.0
    for k in range(n):
        if k > 0:
            h = t[k] - t[k - 1]
            _rot(q, R)
            f = accel[k - 1]
            _jac_F(R, f, leak, F)
            _propagate(P, F, h, q_white, A)
            if scale_q > 0.0:                     # rate-proportional gyro error ("Gyro errors")
                w2 = 0.0
                for i in range(3):
                    w2 += (gyro[k, i] - b[i]) ** 2
                for i in range(3):
                    P[i, i] += scale_q * w2 * h
            if h != last_h:                      # uniform sampling: two exp() once, not per sample
                decay = math.exp(-h / leak)
                al = 1.0 - math.exp(-h / rest_tau)
                last_h = h
            for i in range(3):
                v[i] = decay * v[i] + h * (R[i, 0] * f[0] + R[i, 1] * f[1] + R[i, 2] * f[2] + gz[i])
                phi[i] = (gyro[k, i] - b[i]) * h
            _integrate(q, phi)
            moved = False
            for i in range(3):
                lpg[i] += al * (gyro[k, i] - lpg[i])
                lpa[i] += al * (accel[k, i] - lpa[i])
                if abs(lpg[i] - ang[i]) > rest_thg or abs(lpa[i] - ana[i]) > rest_tha:
                    moved = True
            if moved:
                ang[:] = lpg
                ana[:] = lpa
                rest_since = t[k]
        at_rest = rest_on and t[k] - rest_since >= rest_min
        rests[k] = at_rest
        if k == 0 or t[k] - t_vel >= vel_dt * (1.0 - 1e-9):
            t_vel = t[k]
            _rot(q, R)
            for i in range(3):
                w_now[i] = gyro[k, i] - b[i]
            _centre(R, v, w_now, r, y)
            for i in range(3):
                y[i] = -y[i]                      # the centre velocity's pseudo-measurement 0
            if adapt:
                n_upd += 1                        # cumulative mean until adapt_time has passed
                a = max(min(1.0, vel_dt / adapt_time), 1.0 / (n_upd + prior_n))
                ms += a * (0.5 * (y[0] * y[0] + y[1] * y[1]) - ms)
                tp = _period_step(y[0], y[1], t[k], a, zc, tp)
                rv_k = max(gain * ms * tp * tp, 1e-6) / vel_dt
                for i in range(3):
                    Rv[i, i] = rv_k
            if at_rest:
                _update(P, dx, Hz, Rz, -v, W)
                q = _reset(q, b, v, p, dx)
                _update(P, dx, Hb, Rb, lpg - b, W)
                q = _reset(q, b, v, p, dx)
            else:
                _jac_H(R, w_now, r, H)
                Ss[k] = _update(P, dx, H, Rv, y, W)
                ys[k] = y
                q = _reset(q, b, v, p, dx)
        if use_mag:
            mk = mag[k]
            norm = math.sqrt(mk[0] * mk[0] + mk[1] * mk[1] + mk[2] * mk[2])
            if not mag_on:                        # heading updates once the tilt has converged
                mag_on = max(P[0, 0], P[1, 1]) <= mag_tilt_var
            if mag_on and abs(norm / m_ref - 1.0) <= mag_tol and _mag_yaw(q, mk, decl, R, Hm, yy):
                if _update_heading(P, dx, Hm, mag_var, yy[0], mag_gate, W[0][:, 0], W[1][:, 0], R):
                    q = _reset(q, b, v, p, dx)
                    used[k] = True
        qs[k] = q
        bs[k] = b
        vs[k] = v
        Ps[k] = P[:6, :6]
    return qs, bs, vs, Ps, ys, Ss, used, rests


@njit(cache=True, error_model="numpy")
def _kernel_general(t, gyro, accel, mag, use_mag, r, q0, P0, q_white, leak, rv, vel_dt, mag_var, decl, mag_tol,
            m_ref, mag_tilt_var, mag_gate, adapt, gain, adapt_time, ms0, prior_n, scale_q, rest_par, disp_par):
    """:func:`_kernel` with, in addition, the displacement states (``zero_mean="displacement"``,
    when P0 is 12 x 12), the wave states (``displacement_spectrum="wave"``, 16 x 16), the bias
    columns at a mean or upright attitude and the knee of the rate-proportional gyro error;
    kept apart so that the default's loop stays as lean as it was (the extra branches cost it
    15 %)."""
    n = t.shape[0]
    ne = P0.shape[0]                              # 9, 12 with the displacement states, 16 with the wave states
    disp, wave, leak_p, knee = ne > N_ERR, ne > N_ERR + 3, disp_par[0], disp_par[1]
    zeta, res_gain, tau_hp = disp_par[2], disp_par[3], disp_par[4]
    tau_rb = disp_par[5]                          # the bias columns' attitude: running mean (0: none)
    upright = disp_par[6] > 0.0
    Rbar = np.empty((3, 3))
    Rtb = np.eye(3) if upright else np.zeros((3, 3))  # running mean of the yaw-free attitude Rz(-psi) R
    Rt = np.empty((3, 3))
    n_rb = 0
    arb = 0.0
    hp_on = disp and tau_hp > 0.0                 # statistics of the high-passed displacement
    hp_a = tau_hp / (tau_hp + vel_dt)
    hz = np.zeros((4, 4))                         # rows: 0 last input, 1 first stage, 3 second stage (2 unused); cols: p_x, p_y, v_x, v_y
    zin = np.empty(4)
    vcu = np.empty(3)
    sxx, syy, sxy = ms0, ms0, 0.0                 # running covariance of the high-passed displacement (m^2)
    svv = 2.0 * ms0 * (2.0 * math.pi / 5.0) ** 2  # running mean square of the high-passed velocity (m^2/s^2)
    qw = q_white.copy()                           # the wave states' driving noise is adapted
    rest_on, rest_tau, rest_thg, rest_tha, rest_min = rest_par[0] > 0.0, rest_par[1], rest_par[2], rest_par[3], rest_par[4]
    Rz = np.eye(3) * rest_par[5]
    Rb = np.eye(3) * rest_par[6]
    Hz = np.zeros((3, ne))
    Hb = np.zeros((3, ne))
    Hp = np.zeros((3, ne))
    for i in range(3):
        Hz[i, 6 + i] = 1.0
        Hb[i, 3 + i] = 1.0
        if disp:
            Hp[i, 9 + i] = 1.0
    if wave:                                      # 0 = p_a - x_a + e (module docstring)
        Hp[0, 12] = -1.0
        Hp[1, 14] = -1.0
    lpg = gyro[0].copy()
    lpa = accel[0].copy()
    ang = lpg.copy()
    ana = lpa.copy()
    rest_since = t[0]
    rests = np.zeros(n, dtype=np.bool_)
    qs = np.empty((n, 4))
    bs = np.zeros((n, 3))
    vs = np.zeros((n, 3))
    ps = np.zeros((n, max(3, ne - N_ERR)))
    Ps = np.empty((n, 6, 6))
    ys = np.full((n, 3), np.nan)
    Ss = np.full((n, 3, 3), np.nan)
    used = np.zeros(n, dtype=np.bool_)
    q = q0.copy()
    b = np.zeros(3)
    v = np.zeros(3)
    p = np.zeros(max(3, ne - N_ERR))              # centre displacement (and the wave states x, u per axis)
    P = P0.copy()
    dx = np.zeros(ne)
    zs = np.empty(2)
    W = _workspace(ne)
    R = np.empty((3, 3))
    F = np.zeros((ne, ne))
    A = np.empty((ne, ne))
    phi = np.empty(3)
    wk = np.empty(3)
    vc0 = np.empty(3)
    vc = np.empty(3)
    w_now = np.empty(3)
    y = np.empty(3)
    dp = 1.0
    H = np.empty((3, ne))
    Hm = np.zeros((1, ne))
    Hm[0, 2] = 1.0
    Rv = np.eye(3) * rv
    yy = np.empty(1)
    mag_on = False
    gz = np.array([0.0, 0.0, -G])
    qs[0] = q
    Ps[0] = P[:6, :6]
    t_vel = t[0]
    ms = ms0                                      # running per-axis mean square of v_c,h (or of the displacement)
    tp = 5.0                                      # running period estimate (s)
    w0 = 2.0 * math.pi / tp                       # the wave states' natural frequency (rad/s)
    h_nom = (t[n - 1] - t[0]) / max(n - 1, 1)     # the nominal sample interval (s)
    q_xy = 0.0
    zc = _period_state(ms0)                       # the period's zero-crossing state
    rv_k = rv
    n_upd = 0
    last_h, decay, al = -1.0, 1.0, 0.0
    for k in range(n):
        if k > 0:
            h = t[k] - t[k - 1]
            _rot(q, R)
            f = accel[k - 1]
            for i in range(3):
                wk[i] = gyro[k, i] - b[i]
            if disp:
                _jac_F_displacement(R, f, leak, F, wk, r, leak_p)
                if wave:
                    _jac_F_wave(F, w0, zeta)
            else:
                _jac_F(R, f, leak, F)
            if tau_rb > 0.0:                      # bias columns at the mean attitude (module docstring)
                if arb == 0.0:
                    arb = 1.0 - math.exp(-h / tau_rb)
                n_rb += 1                         # cumulative mean until tau_rb has passed
                a_rb = max(arb, 1.0 / n_rb)
                ps_ = math.atan2(R[1, 0], R[0, 0])            # the current yaw, kept as it is
                cy, sy = math.cos(ps_), math.sin(ps_)
                if not upright:                   # upright: Rtb stays I, Rbar = Rz(psi)
                    for j in range(3):
                        Rt[0, j] = cy * R[0, j] + sy * R[1, j]
                        Rt[1, j] = -sy * R[0, j] + cy * R[1, j]
                        Rt[2, j] = R[2, j]
                    for i in range(3):
                        for j in range(3):
                            Rtb[i, j] += a_rb * (Rt[i, j] - Rtb[i, j])
                for j in range(3):                # Rbar = Rz(psi) mean(Rz(-psi) R)
                    Rbar[0, j] = cy * Rtb[0, j] - sy * Rtb[1, j]
                    Rbar[1, j] = sy * Rtb[0, j] + cy * Rtb[1, j]
                    Rbar[2, j] = Rtb[2, j]
                for i in range(3):
                    for j in range(3):
                        F[i, 3 + j] = -Rbar[i, j]
                        if disp:
                            F[9 + i, 3 + j] = (Rbar[i, (j + 2) % 3] * r[(j + 1) % 3]
                                               - Rbar[i, (j + 1) % 3] * r[(j + 2) % 3])
            _propagate(P, F, h, qw, A)
            if wave:                              # the driving noise's cross term (x, y)
                P[13, 15] += q_xy * h
                P[15, 13] += q_xy * h
            if scale_q > 0.0:                     # rate-proportional gyro error ("Gyro errors")
                w2 = 0.0
                for i in range(3):
                    w2 += (gyro[k, i] - b[i]) ** 2
                if knee > 0.0:
                    w2 = max(0.0, math.sqrt(w2) - knee) ** 2
                for i in range(3):
                    P[i, i] += scale_q * w2 * h
            if disp:
                _centre(R, v, wk, r, vc0)
            if h != last_h:                      # uniform sampling: three exp() once, not per sample
                decay = math.exp(-h / leak)
                al = 1.0 - math.exp(-h / rest_tau)
                dp = math.exp(-h / leak_p)
                last_h = h
            for i in range(3):
                v[i] = decay * v[i] + h * (R[i, 0] * f[0] + R[i, 1] * f[1] + R[i, 2] * f[2] + gz[i])
                phi[i] = (gyro[k, i] - b[i]) * h
            _integrate(q, phi)
            if disp:                              # trapezoid of the centre velocity
                _rot(q, R)
                _centre(R, v, wk, r, vc)
                for i in range(3):
                    p[i] = dp * p[i] + h * 0.5 * (vc[i] + vc0[i])
                if wave:                          # the resonator's mean, as Phi = I + h F
                    for i in range(3, 7, 2):
                        xa, ua = p[i], p[i + 1]
                        p[i] = xa + h * ua
                        p[i + 1] = ua - h * (w0 * w0 * xa + 2.0 * zeta * w0 * ua)
            moved = False
            for i in range(3):
                lpg[i] += al * (gyro[k, i] - lpg[i])
                lpa[i] += al * (accel[k, i] - lpa[i])
                if abs(lpg[i] - ang[i]) > rest_thg or abs(lpa[i] - ana[i]) > rest_tha:
                    moved = True
            if moved:
                ang[:] = lpg
                ana[:] = lpa
                rest_since = t[k]
        at_rest = rest_on and t[k] - rest_since >= rest_min
        rests[k] = at_rest
        if k == 0 or t[k] - t_vel >= vel_dt * (1.0 - 1e-9):
            t_vel = t[k]
            _rot(q, R)
            for i in range(3):
                w_now[i] = gyro[k, i] - b[i]
            if disp:
                for i in range(3):
                    y[i] = -p[i]
                zs[0], zs[1] = -p[0], -p[1]               # the displacement's statistics
                if wave:
                    y[0] += p[3]
                    y[1] += p[5]
            else:
                _centre(R, v, w_now, r, y)
                for i in range(3):
                    y[i] = -y[i]
            if adapt:
                n_upd += 1                        # cumulative mean until adapt_time has passed
                a = max(min(1.0, vel_dt / adapt_time), 1.0 / (n_upd + prior_n))
                if not disp:
                    zs[0], zs[1] = y[0], y[1]
                if hp_on:                         # two first-order high-passes of p_h and v_c,h
                    _centre(R, v, w_now, r, vcu)
                    zin[0], zin[1], zin[2], zin[3] = p[0], p[1], vcu[0], vcu[1]
                    for i in range(4):
                        if n_upd == 1:
                            hz[0, i] = zin[i]
                        y1 = hp_a * (hz[1, i] + zin[i] - hz[0, i])
                        hz[3, i] = hp_a * (hz[3, i] + y1 - hz[1, i])
                        hz[0, i], hz[1, i] = zin[i], y1
                    sxx += a * (hz[3, 0] * hz[3, 0] - sxx)
                    syy += a * (hz[3, 1] * hz[3, 1] - syy)
                    sxy += a * (hz[3, 0] * hz[3, 1] - sxy)
                    svv += a * (hz[3, 2] * hz[3, 2] + hz[3, 3] * hz[3, 3] - svv)
                    ms = 0.5 * (sxx + syy)
                    tp = min(60.0, max(0.2, 2.0 * math.pi * math.sqrt((sxx + syy) / max(svv, 1e-12))))
                else:
                    ms += a * (0.5 * (zs[0] * zs[0] + zs[1] * zs[1]) - ms)
                if not hp_on:
                    tp = _period_step(zs[0], zs[1], t[k], a, zc, tp)
                if disp:                          # L = c <x_h^2> T_p (module docstring)
                    rv_k = max(gain * ms * tp, 1e-8) / vel_dt
                else:
                    rv_k = max(gain * ms * tp * tp, 1e-6) / vel_dt
                for i in range(3):
                    Rv[i, i] = rv_k
                if wave:                          # resonator at the data's period and level
                    w0 = min(2.0 * math.pi / tp, zeta / h_nom)   # Phi = I + F h stays stable
                    if hp_on:
                        qw[13], qw[15], q_xy = 4.0 * zeta * w0 ** 3 * sxx, 4.0 * zeta * w0 ** 3 * syy, 4.0 * zeta * w0 ** 3 * sxy
                    else:
                        qw[13] = qw[15] = 4.0 * zeta * w0 ** 3 * ms
                    Rv[0, 0] = Rv[1, 1] = max(res_gain * ms * tp, 1e-10) / vel_dt
            if at_rest:
                _update_sparse(P, dx, Hz, Rz, -v, W)
                q = _reset(q, b, v, p, dx)
                _update_sparse(P, dx, Hb, Rb, lpg - b, W)
                q = _reset(q, b, v, p, dx)
            elif disp:
                Ss[k] = _update_sparse(P, dx, Hp, Rv, y, W)
                ys[k] = y
                q = _reset(q, b, v, p, dx)
            else:
                _jac_H(R, w_now, r, H)
                Ss[k] = _update(P, dx, H, Rv, y, W)
                ys[k] = y
                q = _reset(q, b, v, p, dx)
        if use_mag:
            mk = mag[k]
            norm = math.sqrt(mk[0] * mk[0] + mk[1] * mk[1] + mk[2] * mk[2])
            if not mag_on:                        # heading updates once the tilt has converged
                mag_on = max(P[0, 0], P[1, 1]) <= mag_tilt_var
            if mag_on and abs(norm / m_ref - 1.0) <= mag_tol and _mag_yaw(q, mk, decl, R, Hm, yy):
                if _update_heading(P, dx, Hm, mag_var, yy[0], mag_gate, W[0][:, 0], W[1][:, 0], R):
                    q = _reset(q, b, v, p, dx)
                    used[k] = True
        qs[k] = q
        bs[k] = b
        vs[k] = v
        ps[k] = p
        Ps[k] = P[:6, :6]
    return qs, bs, vs, ps, Ps, ys, Ss, used, rests


def mekf_jacobians(q, omega_hat, force, lever_arm, leak: float, displacement_leak: float | None = None,
                   wave: tuple | None = None):
    """The error-state matrices of one step (module docstring), as the filter computes them.

    Parameters
    ----------
    q : array_like, shape (4,)
        Nominal attitude ``[w, x, y, z]`` (unit).
    omega_hat : array_like, shape (3,)
        Bias-corrected body rate (rad/s).
    force : array_like, shape (3,)
        Specific force at the sensor, body frame (m/s^2).
    lever_arm : array_like, shape (3,)
        r^b (m).
    leak : float
        tau_v (s).
    displacement_leak : float, optional
        tau_p (s): given, the error state has the three displacement states too.
    wave : (float, float), optional
        (omega_0 in rad/s, zeta): given with ``displacement_leak``, the error state has the four
        wave-resonator states too (x, u per horizontal axis), 16 in all.

    Returns
    -------
    F : ndarray, shape (9, 9), (12, 12) with the displacement states, (16, 16) with the wave states
        Continuous-time error dynamics (1/s).
    H : ndarray, shape (3, 9), (3, 12) or (3, 16)
        Jacobian of the centre-of-rotation velocity :func:`centre_velocity` with respect to
        the error state.
    """
    R = np.empty((3, 3))
    _rot(np.asarray(q, dtype=float), R)
    ne = N_ERR if displacement_leak is None else N_ERR + (7 if wave is not None else 3)
    F = np.zeros((ne, ne))
    H = np.empty((3, ne))
    w, r = np.asarray(omega_hat, dtype=float), np.asarray(lever_arm, dtype=float)
    if displacement_leak is None:
        _jac_F(R, np.asarray(force, dtype=float), float(leak), F)
    else:
        _jac_F_displacement(R, np.asarray(force, dtype=float), float(leak), F, w, r, float(displacement_leak))
        if wave is not None:
            _jac_F_wave(F, float(wave[0]), float(wave[1]))
    _jac_H(R, w, r, H)
    return F, H


def centre_velocity(q, v, omega_hat, lever_arm) -> np.ndarray:
    """Earth-frame velocity of the centre of rotation, :math:`\\mathbf v - R(\\hat{\\boldsymbol\\omega}
    \\times\\mathbf r)` (m/s), shape (3,), from the sensor's velocity ``v`` and attitude ``q``."""
    R = np.empty((3, 3))
    _rot(np.asarray(q, dtype=float), R)
    return np.asarray(v, dtype=float) - R @ np.cross(np.asarray(omega_hat, dtype=float),
                                                     np.asarray(lever_arm, dtype=float))


def quat_exp(phi) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of the rotation vector ``phi`` (rad), shape (4,)."""
    return _qexp(np.asarray(phi, dtype=float))


def _initial_attitude(imu: ImuData, cfg: MekfConfig):
    """Quaternion from the first accelerometer sample (and magnetometer yaw), the reference field magnitude."""
    f = imu.accel[0]
    roll = math.atan2(f[1], f[2])
    pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
    yaw, m_ref = 0.0, 1.0
    if imu.mag is not None:
        yaw = float(tilt_compensated_yaw(imu.mag[0], roll, pitch, cfg.mag_declination))
        n_ref = int(np.searchsorted(imu.t, imu.t[0] + cfg.mag_reference_s)) + 1
        m_ref = float(np.median(np.linalg.norm(imu.mag[:n_ref], axis=1)))
        if not m_ref > 0.0:
            raise ValueError("imu.mag is zero over the reference seconds; no heading can be taken from it")
    return quat_from_euler(np.array([roll, pitch, yaw])), m_ref


def run_mekf(imu: ImuData, config: MekfConfig | None = None, name: str = "mekf") -> MekfEstimate:
    """Run the multiplicative quaternion EKF (module docstring) over a record.

    With ``config.hull_switch`` (the default) the output is the general model's until the end of
    the first ``hull_window`` seconds and, when the hull test
    (:mod:`shipekf.filters.motion_profile`) passes on that window, the hull model's
    (:meth:`MekfConfig.hull_config`, run from the first sample) from the first sample after it
    before which the two models' tilts have agreed for ``hull_settle`` seconds; else still the
    general model's.  Each output uses samples up to its own time (but for two start values:
    the module docstring, *Update and reset*); at the switch the estimate steps from one
    model's to the other's, by no more than their agreement allows
    (:mod:`shipekf.filters.motion_profile`).  The general model runs over the window, and
    over twice as many samples each time the two have not yet agreed, up to the whole record.

    Parameters
    ----------
    imu : ImuData
        Times (s, strictly increasing, need not be uniform), gyro (rad/s), accelerometer
        (m/s^2) and, optionally, magnetometer samples (any unit).
    config : MekfConfig, optional
        Default ``MekfConfig()``: the MTi-600 datasheet figures, no lever arm.
    name : str
        Label of the returned estimate.

    Returns
    -------
    MekfEstimate
        ``euler`` (N, 3) rad (ZYX, from ``quat``), ``quat`` (N, 4), ``gyro_bias`` (N, 3)
        rad/s, ``P`` (N, 6, 6), ``velocity`` (N, 3) m/s, ``displacement`` (N, 3) m with
        ``zero_mean="displacement"`` (else None), ``mag_used`` (N,) bool with a magnetometer
        (else None) and ``rest`` (N,) bool, the samples detected at rest.  The innovation
        fields hold the zero-mean innovations (m/s, or m with ``zero_mean="displacement"``)
        and their covariances at the samples where that update ran (NaN elsewhere; with the
        hull model chosen, NaN before ``switch_index``, since the general model's are in m/s).
        ``profile``, ``switch_index`` and ``hull_test`` say which model the output is.

    Raises
    ------
    ValueError
        For an input that is not an ``ImuData`` or a config that is not a ``MekfConfig``
        (``ImuData`` itself rejects non-finite samples, wrong shapes and non-increasing
        times), or a state that became non-finite.
    """
    cfg = _checked(imu, config)
    if not cfg.hull_switch:
        return _run_model(imu, cfg, name)
    general = replace(cfg, hull_switch=False)
    head = _head(imu, general, name)
    if head is None:
        return _run_model(imu, general, name)
    n_w, est, test, start = head
    if not test.hull:
        return replace(_run_model(imu, general, name), hull_test=test)
    hull = _run_model(imu, cfg.hull_config(), name)
    if cfg.hull_settle is None:
        return _splice(est, hull, n_w, test)
    n = len(imu)
    while True:                                   # the general model over twice the samples each time
        n_h = len(est)
        agree = tilt_agreement(hull.quat[:n_h], est.quat, hull.P[:n_h, :2, :2])
        k = settle_index(agree, imu.t[:n_h], n_w, cfg.hull_settle)
        if k is not None and k < n:
            return _splice(est, hull, k, test)
        if n_h == n:
            return replace(est, hull_test=test)   # never settled: the general model throughout
        n_h = min(n, 2 * n_h)
        est = _run_model(imu, general, name) if n_h == n else _run_model(imu.slice(0, n_h), general, name, start=start)


def hull_test_of(imu: ImuData, config: MekfConfig | None = None) -> HullTest | None:
    """What the hull switch of :func:`shipekf.run_mekf` reads on ``imu`` with ``config`` (default
    ``MekfConfig()``), without running the rest of the record: the general model over the
    first ``hull_window`` seconds and :func:`shipekf.filters.motion_profile.hull_test` on it;
    None for a record no longer than the window.  ``hull_switch`` itself is not consulted."""
    cfg = _checked(imu, config)
    if cfg.zero_mean != "velocity":
        raise ValueError(f"hull_test_of needs the general model (zero_mean = 'velocity'), got zero_mean = "
                         f"{cfg.zero_mean!r}")
    head = _head(imu, replace(cfg, hull_switch=False), "mekf")
    return None if head is None else head[2]


def _checked(imu, config) -> MekfConfig:
    """The config (default ``MekfConfig()``), after the types of both arguments are checked."""
    if not isinstance(imu, ImuData):
        raise ValueError(f"imu must be an ImuData, got {type(imu).__name__}")
    cfg = MekfConfig() if config is None else config
    if not isinstance(cfg, MekfConfig):
        raise ValueError(f"config must be a MekfConfig, got {type(cfg).__name__}")
    return cfg


def _head(imu: ImuData, general: MekfConfig, name: str):
    """(n_w, the general model's estimate over the first n_w samples, its hull test, the
    record's start values that run took: :func:`_run_model`'s ``start``), or None
    when the record is no longer than the window; ``general`` has ``hull_switch`` off and the
    switch's window and limits."""
    if imu.t[-1] - imu.t[0] <= general.hull_window:
        return None
    n_w = int(np.searchsorted(imu.t, imu.t[0] + general.hull_window))
    if n_w < 2:
        raise ValueError(f"mekf.hull_window = {general.hull_window!r} s holds {n_w} sample of this record "
                         f"(t[1] - t[0] = {imu.t[1] - imu.t[0]:g} s); it needs at least 2")
    start = (*_initial_attitude(imu, general), imu.fs)
    est = _run_model(imu.slice(0, n_w), general, name, start=start)
    return n_w, est, hull_test(imu.gyro[:n_w], est.quat, est.rest, general.hull_rate_limit,
                               general.hull_tilt_limit), start


def _splice(head: MekfEstimate, hull: MekfEstimate, n_w: int, test: HullTest) -> MekfEstimate:
    """The general model's estimate (``head``, at least ``n_w`` samples) before sample ``n_w``
    and the hull model's from it on; the
    fields only one model has (the displacement, the innovations, whose units differ) are the
    hull model's from ``n_w`` on and NaN before.  Written into ``hull``'s own arrays, which
    nothing else holds, so that a long record's covariances are not copied again."""
    for name in ("euler", "gyro_bias", "P", "quat", "velocity", "rest", "mag_used"):
        part = getattr(hull, name)
        if part is not None:
            part[:n_w] = getattr(head, name)[:n_w]
    for name in ("innovation", "innovation_cov", "displacement"):
        getattr(hull, name)[:n_w] = np.nan
    return replace(hull, profile="hull", switch_index=n_w, hull_test=test)


def _run_model(imu: ImuData, cfg: MekfConfig, name: str, start=None) -> MekfEstimate:
    """One model (``cfg.hull_switch`` off) over the whole of ``imu``; ``start`` = (q0, the
    reference field, the sample rate) of a longer record ``imu`` begins, so that a run over its
    first samples is that record's run over them."""
    q0, m_ref = _initial_attitude(imu, cfg) if start is None else start[:2]
    fs = imu.fs if start is None else start[2]
    use_mag = imu.mag is not None
    disp = cfg.zero_mean == "displacement"
    wave = disp and cfg.displacement_spectrum == "wave"
    extra_p0 = np.full(3, cfg.displacement_std**2) if disp else np.zeros(0)
    if wave:                                      # x, u per horizontal axis, at a 5 s period
        extra_p0 = np.r_[extra_p0, np.tile([1.0, (2.0 * math.pi / 5.0) ** 2], 2) * cfg.displacement_std**2]
    P0 = np.diag(np.r_[cfg.tilt_std**2, cfg.tilt_std**2, cfg.yaw_std**2,
                       np.full(3, cfg.gyro_bias_std**2), np.full(3, cfg.initial_velocity_std**2), extra_p0])
    q_white = np.r_[np.full(3, cfg.gyro_noise_density**2), np.full(3, cfg.gyro_bias_walk**2),
                    np.full(3, cfg.accel_noise_density**2), np.zeros(extra_p0.size)]
    rate = min(cfg.velocity_rate, fs)
    level_std = cfg.displacement_std if disp else cfg.velocity_std
    rv = 2.0 * level_std**2 * cfg.velocity_time * rate
    mag = imu.mag if use_mag else np.zeros((1, 3))
    c = np.ascontiguousarray
    args = (c(imu.t), c(imu.gyro), c(imu.accel), c(mag), use_mag, np.asarray(cfg.lever_arm, dtype=float), q0, P0,
            q_white, cfg.velocity_leak, rv, 1.0 / rate, cfg.mag_std**2, cfg.mag_declination, cfg.mag_norm_tol, m_ref,
            cfg.mag_tilt_std**2, MAG_GATE, bool(cfg.velocity_adapt),
            cfg.displacement_gain if disp else cfg.velocity_gain, cfg.adapt_time, level_std**2,
            cfg.adapt_prior_s * rate, cfg.gyro_scale_noise**2,
            np.array([float(cfg.rest_detect), cfg.rest_filter_tau, cfg.rest_gyro_th, cfg.rest_accel_th,
                      cfg.rest_time, cfg.zupt_std**2, cfg.gyro_noise_density**2 * rate]))
    if disp or cfg.gyro_scale_knee > 0.0 or cfg.bias_attitude_tau > 0.0:
        qs, bs, vs, ps, Ps, ys, Ss, used, rests = _kernel_general(
            *args, np.array([cfg.displacement_leak, cfg.gyro_scale_knee, cfg.wave_damping, cfg.wave_residual_gain,
                             cfg.stat_highpass, cfg.bias_attitude_tau, float(cfg.bias_upright)]))
    else:
        qs, bs, vs, Ps, ys, Ss, used, rests = _kernel(*args)
    # a NaN never leaves the state again (every step multiplies it in), so the last sample
    # tells; the full scan runs only to name the first bad sample
    if not (np.isfinite(qs[-1]).all() and np.isfinite(Ps[-1]).all()):
        bad = ~(np.isfinite(qs).all(axis=1) & np.isfinite(Ps).all(axis=(1, 2)))
        raise ValueError(f"run_mekf: the filter state became non-finite at sample {int(np.flatnonzero(bad)[0])}")
    return MekfEstimate(t=imu.t, euler=_euler_rows(qs), gyro_bias=bs, P=Ps, innovation=ys,
                        innovation_cov=Ss, name=name, quat=qs, velocity=vs,
                        displacement=ps[:, :3] if disp else None,
                        mag_used=used if use_mag else None, rest=rests,
                        profile=("hull" if wave else "displacement") if disp else "general")
