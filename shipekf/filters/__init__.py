"""Attitude filters and what they share: configurations (:mod:`~shipekf.filters.config`), the
Euler-angle kinematics and Jacobian (:mod:`~shipekf.filters.kinematics`), measurement functions
(:mod:`~shipekf.filters.measurements`), the paper's EKF on filterpy (:mod:`~shipekf.filters.ekf`), its
batched twin (:mod:`~shipekf.filters.batch`, :mod:`~shipekf.filters.batch_kernel`), the complementary
filter (:mod:`~shipekf.filters.complementary`), peer filters (:mod:`~shipekf.filters.peers`) and the
:class:`~shipekf.filters.estimate.Estimate` they return.  Nothing here imports :mod:`shipekf.sea`:
a filter sees only the IMU samples, the datasheet and the mounting.
"""
