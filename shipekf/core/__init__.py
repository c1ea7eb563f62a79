"""The bottom layer: frames, angles and rotations (:mod:`~shipekf.core.conventions`), one-line
validation errors (:mod:`~shipekf.core.validate`) and atomic file output (:mod:`~shipekf.core.files`).
"""
