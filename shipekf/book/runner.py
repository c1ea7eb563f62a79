"""Execute a notebook of the book under a given scenario (papermill's parameters convention)."""
from __future__ import annotations

from pathlib import Path

from shipekf.core.files import atomic_path
from shipekf.study.scenario import Scenario


def run_notebook(notebook, output, scenario: Scenario, seed: int = 0, kernel_name: str = "python3") -> Path:
    """Execute ``notebook`` into ``output`` with ``scenario`` and ``seed``.

    The scenario is saved as ``<output>.scenario.toml`` and its path injected as the
    ``scenario_file`` parameter (with ``seed``) after the cell tagged ``parameters``; papermill
    writes the injected values as Python literals, so no value is executed as code.  The cwd
    is the notebook's folder, as in the book build.  ``output`` appears only if execution
    succeeds.
    """
    import papermill

    notebook, output = Path(notebook).resolve(), Path(output)
    toml_path = output.with_name(output.name + ".scenario.toml")
    scenario.save(toml_path)
    with atomic_path(output, suffix=".ipynb") as tmp:
        papermill.execute_notebook(str(notebook), str(tmp), kernel_name=kernel_name,
                                   parameters={"scenario_file": str(toml_path.resolve()), "seed": int(seed)},
                                   cwd=str(notebook.parent), progress_bar=False, log_output=False)
    return output
