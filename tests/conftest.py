"""Shared pytest fixtures (keep this file light: no heavy imports, no builds)."""

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """Absolute path of the repository root (where pyproject.toml lives)."""
    return REPO_ROOT
