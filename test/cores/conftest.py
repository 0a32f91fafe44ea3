"""Fixtures of the core tests (helpers live in cores_helpers.py)."""

from __future__ import annotations

import cores_helpers  # noqa: F401  (first: it puts src/ on sys.path when the packages are not installed)
import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
