"""Readers of recorded IMU logs: BROAD trials (:mod:`~shipekf.logs.broad`), Xsens MT Manager exports
(:mod:`~shipekf.logs.xsens`), :func:`~shipekf.read_log`, which picks the reader, and NMEA 0183 GNSS logs
(:mod:`~shipekf.logs.nmea`).
"""
