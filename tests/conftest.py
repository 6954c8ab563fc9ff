"""Shared fixtures: the reference vectors and small helpers."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

FIXTURES = Path(__file__).parent / "fixtures"


@pytest.fixture(scope="session")
def vectors() -> dict[str, Any]:
    """High-accuracy reference numbers (copy of shared/reference/vectors.json)."""
    return json.loads((FIXTURES / "vectors.json").read_text())


@pytest.fixture()
def trim() -> np.ndarray:
    return np.array([[0.0, 0.0, 0.5, 0.5, 0.5, 0.5]])
