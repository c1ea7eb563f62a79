"""The sealed test seeds (shipekf.study.sealed): the committed rule gives the committed table, the
seeds are disjoint from every seed the project has read, and nothing else names one."""
from __future__ import annotations

import importlib
import pkgutil
import subprocess
from pathlib import Path

import pytest

from shipekf.study import sealed

ROOT = Path(__file__).resolve().parents[1]


def test_the_rule_gives_the_table():
    assert tuple(sealed.SEALED) == sealed.STUDIES
    for study in sealed.STUDIES:
        assert sealed.SEALED[study] == sealed.draw(study)
        assert len(sealed.SEALED[study]) == sealed.N_SEEDS >= 20
    assert sealed.draw("faults", 3) == sealed.SEALED["faults"][:3]
    assert sealed.draw("faults-2", 3) != sealed.SEALED["faults"][:3]


def test_the_seeds_are_disjoint_from_every_seed_read_before():
    every = [s for row in sealed.SEALED.values() for s in row]
    assert len(set(every)) == len(every) and min(every) >= sealed.FLOOR and max(every) < 2**63
    read = set()
    import shipekf.study as study

    for info in pkgutil.iter_modules(study.__path__, "shipekf.study."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if name.endswith("SEEDS") and isinstance(value, (tuple, range)):
                if tuple(value) in sealed.SEALED.values():    # a study scoring its sealed row (by name)
                    continue
                read.update(int(v) for v in value)
    assert len(read) > 100 and max(read) < sealed.FLOOR
    assert not read & set(every)


def test_no_other_file_names_a_sealed_seed():
    """A sealed seed is read by its study, through this module, once its design is frozen;
    no other committed file holds one (a notebook or a test that did would have read it)."""
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    every = {str(s) for row in sealed.SEALED.values() for s in row}
    for name in files:
        path = ROOT / name
        if (name == "shipekf/study/sealed.py" or not path.is_file()
                or path.suffix not in {".py", ".ipynb", ".md", ".toml", ".yml", ".txt"}):
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        hits = [s for s in every if s in text]
        assert not hits, f"{name} names sealed seed(s) {hits[:3]}"


@pytest.mark.parametrize("study, n, message", [("", 3, "must be a non-empty name"), ("faults", 0, r"n = 0"),
                                               ("faults", True, "n = True"), ("faults", 2.0, "n = 2.0")])
def test_bad_draws_are_one_line(study, n, message):
    with pytest.raises(ValueError, match=message):
        sealed.draw(study, n)
