"""What the book's notebooks call: parameters and glue (:mod:`~shipekf.book.notebook`), every figure
(:mod:`~shipekf.book.plots`, the only module that imports matplotlib), book variants
(:mod:`~shipekf.book.variant`) and the notebook runner (:mod:`~shipekf.book.runner`).
"""
