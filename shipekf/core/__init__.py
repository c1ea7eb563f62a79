"""The bottom layer: frames, angles and rotations (:mod:`~shipekf.core.conventions`), one-line
validation errors (:mod:`~shipekf.core.validate`), atomic file output (:mod:`~shipekf.core.files`) and
the compiled kernels' ``njit``, cached on the sources it compiles (:mod:`~shipekf.core.jit`).
"""
