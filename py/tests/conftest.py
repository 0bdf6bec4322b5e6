"""Shared fixtures of the tactile test suite.

The real trace is read from ``<repo root>/../shared/data/``, never copied into
the repository. Missing data fails the run when ``CI=true`` and skips the test
with a message otherwise.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


def _require(path: Path) -> Path:
    if path.exists():
        return path
    message = f"test data {path} is missing (it lives outside the repository in ../shared/data)"
    if os.environ.get("CI") == "true":
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    """The repository root (the directory holding Cargo.toml and py/)."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def sdb_path() -> Path:
    """The real IoTactileSim trace ``sDB.txt`` (operator side, 25,000 rows at 1 kHz)."""
    return _require(SHARED_DATA / "iotactilesim" / "sDB.txt")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so every test sees the same data on every run."""
    return np.random.default_rng(20261214)
