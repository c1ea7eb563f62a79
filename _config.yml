# Jupyter Book 1.x configuration (jupyter-book>=1.0.4,<2; 2.x ignores this file).
# The book root is the repository root: `make book` runs scripts/build_book.sh,
# which executes every notebook (shipekf.book.execute) while it runs
# `jupyter-book build . --config <its copy> --all -W -n --keep-going`; HTML lands in _build/html.
title: "shipekf: an executable EKF ship-attitude paper"
author: shipekf developers
copyright: ""
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - .git
  - .ci
  - .pytest_cache
  - "*.egg-info"
  - "**.ipynb_checkpoints"
  - README.md
  - tests
  - scripts
  - shipekf

execute:
  # force: a build run by hand executes every notebook itself (the cache's key ignores changes
  # to shipekf/). scripts/build_book.sh instead executes them on all cores into an emptied
  # cache of its own (shipekf.book.execute) and builds with a copy of this file that says
  # "cache"; that cache is deleted when the script exits, so nothing stale is ever served
  execute_notebooks: force
  timeout: 600               # seconds per cell (the default 30 is too short for sweeps)
  allow_errors: false
  run_in_temp: false         # cwd = the notebook's folder
  stderr_output: show        # library warnings on stderr stay visible and do not fail -W

bibtex_bibfiles:
  - book/references.bib

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - substitution
    - deflist

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  comments:
    hypothesis: false
    utterances: false

launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  deepnote_url: ""
  thebe: false

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline   # bundles MathJax 3 into _static/mathjax (no CDN)
    - sphinx.ext.autodoc       # book/api.md: the API reference, from the docstrings
    - sphinx.ext.napoleon      # ... which are numpydoc style
  local_extensions:
    await_notebooks: book/_ext  # the build script executes notebooks while Sphinx reads: wait for each
    dedupe_scripts: book/_ext   # Sphinx 7.4 repeats inline scripts: a console error per page
    paper_equations: book/_ext  # labels paper-eq-N show the paper's equation numbers
    plain_marks: book/_ext      # the execution table says ok/failed, not emoji an old font shows as boxes
  config:
    nb_execution_raise_on_error: true   # a failing cell fails the build
    nb_execution_show_tb: true          # put the traceback in the build log
    nb_merge_streams: true
    bibtex_reference_style: author_year
    html_show_copyright: false
    numfig: true
    math_numfig: true
    html_context:
      default_mode: auto   # pydata theme: an empty mode logs a console error on a first visit
    # API reference (book/api.md): autodoc + napoleon, numpydoc docstrings
    napoleon_numpy_docstring: true
    napoleon_google_docstring: false
    napoleon_use_rtype: true
    autodoc_member_order: bysource
    autodoc_typehints: none          # the docstrings give types with units and shapes
    autodoc_preserve_defaults: true  # defaults as written (``5.0 * DEG``), not evaluated
    add_module_names: false          # the section headings name the module
    # Numpydoc type fields ("ndarray, shape (N, 3)", "array_like", "float, optional") are
    # turned into py:class references by the Python domain.  Their plain type words, shape
    # notes and the names of libraries without an intersphinx inventory (the build is
    # offline) have no target: silence exactly those, nothing else.
    nitpick_ignore_regex:
      # type words
      - [py:class, "ndarray|array_like|optional|callable|sequence|iterable|mapping|subset|path|Path"]
      # shapes: "shape (N, 3)" gives "shape", "N", "3"; named sizes and counts
      - [py:class, "shape|[A-Za-z]|[0-9]+|dim_z|n_[a-z]+|derivatives \\+ 1|[0-9]+ floats|length [A-Z]|each [A-Z] samples"]
      # value sets: {"eq37", "dnv"} gives '{"eq37"' and '"dnv"}'; {2, 3} gives "{2" and "3}"
      - [py:class, '\{?("[^"]*"|[0-9]+)\}?']
      # mappings, "dict of str -> Estimate"
      - [py:class, "str ->.*"]
      # libraries without an intersphinx inventory (the build is offline)
      - ["py:(class|func|meth|mod|obj)", "(numpy|pandas|scipy|matplotlib|sympy|datetime)\\..+"]
