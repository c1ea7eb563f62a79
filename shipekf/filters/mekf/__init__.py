r"""The recommended attitude filter, :func:`shipekf.run_mekf`: a multiplicative (error-state) quaternion EKF.

Not the paper's filter (that is :mod:`shipekf.filters.ekf`, the faithful reproduction): this one
is built for real motion, a hull in waves or a sensor in the hand, where the accelerometer
measures far more than gravity.  It uses only what a filter on a real ship has: the IMU
samples, the datasheet figures and, when known, the mounting (the lever arm of the sensor from
the centre of rotation); no sea state and no truth.

It estimates the attitude quaternion, the gyro bias and the sensor's integrated velocity, and
holds the tilt with a pseudo-measurement that a platform in waves (or in a hand) goes nowhere
on average.  Two models share one kernel: the *general* model holds the velocity of the centre
of rotation at zero on average, with a level taken from the data; the *hull* model holds the
displacement at zero and models the horizontal sway and surge as two wave resonators at the
data's period.  ``MekfConfig.model = "auto"`` (the default) chooses between them from the data
(:mod:`~shipekf.filters.mekf.switch`).  A magnetometer, when given, corrects the heading and
nothing else; without one the yaw is unobserved and its variance says so.  On a ship, GNSS
velocity (and a heading sensor) aid it, and a manoeuvre detected from the data suspends the
zero-mean model; ``MekfEstimate.valid`` says where the stated roll and pitch accuracy is
:data:`~shipekf.filters.mekf.estimate.STATED_ACCURACY` or better.

The parts, one module each:

- :mod:`~shipekf.filters.mekf.config`: :class:`shipekf.MekfConfig`, the settings a user may change;
- :mod:`~shipekf.filters.mekf.design`: :class:`~shipekf.filters.mekf.design.MekfDesign`, the design's constants
  (:data:`~shipekf.filters.mekf.design.DESIGN`);
- :mod:`~shipekf.filters.mekf.run`: :func:`shipekf.run_mekf` and the hull switch's run;
- :mod:`~shipekf.filters.mekf.switch`: the hull test and the models' agreement;
- :mod:`~shipekf.filters.mekf.kernel`: the one compiled loop over the samples;
- :mod:`~shipekf.filters.mekf.model`: the error dynamics and the measurement Jacobians;
- :mod:`~shipekf.filters.mekf.aiding`: GNSS velocity, heading and the earth frame's North;
- :mod:`~shipekf.filters.mekf.level`: the level and period of the zero-mean error;
- :mod:`~shipekf.filters.mekf.covariance`: the prediction, the updates and the reset;
- :mod:`~shipekf.filters.mekf.rotations`: quaternions, rotations and Euler angles;
- :mod:`~shipekf.filters.mekf.estimate`: :class:`shipekf.MekfEstimate` and the Euler covariance.

The book's chapter *A filter for real motion* tests the filter; *The MEKF's design* says why each
part is as it is, with the runs that chose it.
"""
from shipekf.filters.mekf.config import MODELS, MekfConfig
from shipekf.filters.mekf.design import DESIGN, MekfDesign
from shipekf.filters.mekf.estimate import STATED_ACCURACY, MekfEstimate, euler_covariance
from shipekf.filters.mekf.model import centre_velocity, mekf_jacobians
from shipekf.filters.mekf.rotations import quat_exp
from shipekf.filters.mekf.run import hull_test_of, run_mekf

__all__ = ["MekfConfig", "MekfDesign", "DESIGN", "MODELS", "MekfEstimate", "run_mekf", "hull_test_of",
           "mekf_jacobians", "centre_velocity", "quat_exp", "euler_covariance",
           "STATED_ACCURACY"]
