"""The wheel a user would install: its top-level names, its command and its runtime dependencies.

Built with pip from the checkout (an isolated build that fetches setuptools from the package index,
as a user's ``pip install .`` does); skips with pip's reason when that build cannot run here.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from email.parser import Parser

import pytest
from conftest import REPO


#: what a build of the checkout must not see or leave behind (setuptools writes build/ and *.egg-info into the
#: source tree it builds: a second egg-info beside the checkout's makes `calibrate` two distributions)
_NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", ".ci-venv", "build", "*.egg-info", "__pycache__", "out",
                                      ".pytest_cache", "*.whl")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    source = out / "source"
    shutil.copytree(REPO, source, ignore=_NOT_SOURCES, symlinks=True)
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(out), str(source)],
                           capture_output=True, text=True, timeout=300)
    files = sorted(out.glob("*.whl"))
    if built.returncode != 0 or not files:
        pytest.skip(f"pip could not build the wheel here: {built.stderr.strip()[-400:]}")
    return zipfile.ZipFile(files[0])


def _dist_info(wheel, name):
    [path] = [n for n in wheel.namelist() if n.endswith(f".dist-info/{name}")]
    return wheel.read(path).decode()


def test_the_wheel_installs_no_top_level_cli_module(wheel):
    top = {name.split("/")[0] for name in wheel.namelist() if not name.split("/")[0].endswith(".dist-info")}
    assert top == {"calibrate", "calibrate_cli"}, top
    assert not any(name in ("cli.py", "cli/__init__.py") for name in wheel.namelist())
    # the front end installed is the repository's cli.py, under the package name the command points at
    assert wheel.read("calibrate_cli/cli.py") == (REPO / "cli.py").read_bytes()
    assert "calibrate = calibrate_cli.cli:run" in _dist_info(wheel, "entry_points.txt")
    assert any(n.startswith("calibrate/robots/") and n.endswith(".toml") for n in wheel.namelist())   # the nominal models


def test_the_distribution_name_is_not_the_taken_one_and_matplotlib_is_not_required(wheel):
    metadata = Parser().parsestr(_dist_info(wheel, "METADATA"))
    assert metadata["Name"] == "mocap-calibrate"      # `calibrate` on the package index is another project
    required = [r.split(";")[0].strip() for r in metadata.get_all("Requires-Dist") or [] if "extra ==" not in r]
    names = {r.split(">")[0].split("=")[0].split("<")[0].strip().lower() for r in required}
    assert {"numpy", "scipy", "ezc3d", "pin", "click"} <= names
    assert "matplotlib" not in names      # every report draws its SVG itself (calibrate.io.svg)
