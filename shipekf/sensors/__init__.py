"""The inertial sensor: datasheet figures (:mod:`~shipekf.sensors.datasheet`), the IMU error model
(:mod:`~shipekf.sensors.imu`), the magnetometer (:mod:`~shipekf.sensors.magnetometer`) , the
samples every filter takes (:mod:`~shipekf.sensors.imu_data`) and the GNSS velocity and heading that may
aid it (:mod:`~shipekf.sensors.gnss_data`).
"""
