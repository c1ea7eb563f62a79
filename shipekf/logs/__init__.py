"""Readers of recorded IMU logs: BROAD trials (:mod:`~shipekf.logs.broad`), Xsens MT Manager exports
(:mod:`~shipekf.logs.xsens`), and :func:`~shipekf.read_log`, which picks the reader.
"""
