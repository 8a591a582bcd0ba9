"""Shared fixtures: the third-party C3D files live in ../shared/c3d beside the checkout, never in it."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_C3D = REPO.parent / "shared" / "c3d"


@pytest.fixture
def shared_c3d() -> Path:
    """Folder of the real third-party C3D files; tests using it skip when it is absent."""
    if not (SHARED_C3D / "SOURCES.md").is_file():
        pytest.skip(f"the third-party C3D files are not here ({SHARED_C3D} is absent; "
                    "they come with the project's shared/ folder, not with a clone)")
    return SHARED_C3D
