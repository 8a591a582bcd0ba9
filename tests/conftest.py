"""Shared fixtures: the third-party C3D files live in ../shared/c3d beside the checkout, never in it."""

from __future__ import annotations

import os
from pathlib import Path

# small matrices everywhere: one BLAS thread per test worker (pytest runs two, see pyproject.toml);
# set before numpy is first imported by a test module
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_C3D = REPO.parent / "shared" / "c3d"
REALDATA = REPO.parent / "shared" / "realdata"


@pytest.fixture
def shared_c3d() -> Path:
    """Folder of the real third-party C3D files; tests using it skip when it is absent."""
    if not (SHARED_C3D / "SOURCES.md").is_file():
        pytest.skip(f"the third-party C3D files are not here ({SHARED_C3D} is absent; "
                    "they come with the project's shared/ folder, not with a clone)")
    return SHARED_C3D


@pytest.fixture(scope="session")
def realdata() -> Path:
    """Folder of the third-party real data sets; tests using it skip when it is absent."""
    if not (REALDATA / "SOURCES.md").is_file():
        pytest.skip(f"the third-party real data sets are not here ({REALDATA} is absent; they come with the "
                    "project's shared/ folder, not with a clone)")
    return REALDATA


@pytest.fixture(scope="module")
def rv2a_out(tmp_path_factory) -> Path:
    """``calibrate arm samples/rv2a -o OUT`` run once per test module (a module may add files to it)."""
    from click.testing import CliRunner

    from cli import main

    folder = tmp_path_factory.mktemp("rv2a") / "out"
    result = CliRunner().invoke(main, ["arm", str(REPO / "samples" / "rv2a"), "-o", str(folder), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder
