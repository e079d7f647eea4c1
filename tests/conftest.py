"""Shared fixtures: where the reference data lives, and a skip that says why."""
from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REFERENCE = SHARED / "reference" / "tangle_code"


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """``../shared/reference/tangle_code``; tests that need it skip (with the reason) without it."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE} (CI provides ../shared)")
    return REFERENCE
