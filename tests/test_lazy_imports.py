"""The packages' names load on first use: the arm command's modules do not import the hand, the
inverse kinematics, the batch's process pools, scipy or the ROS bag reader (rosbags); every exported name
still resolves."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

ARM_COMMAND = """
import json, sys
import cli
from calibrate.arm.outputs import run_arm
from calibrate.arm.pipeline import ArmOptions
from calibrate.arm.spec import load_spec
from calibrate.arm.validate import check_same_robot
from calibrate.io.session import load_arm_session
from calibrate.kinematics.chain import load_model
print(json.dumps(sorted(sys.modules)))
"""


def test_the_arm_commands_modules_leave_the_hand_ik_batch_and_scipy_unloaded():
    done = subprocess.run([sys.executable, "-c", ARM_COMMAND], capture_output=True, text=True, check=True)
    loaded = set(json.loads(done.stdout))
    assert "calibrate.arm.pipeline" in loaded
    for module in ("calibrate.hand", "calibrate.ik", "calibrate.simulate", "calibrate.arm.batch", "calibrate.arm.compensate",
                   "scipy", "matplotlib", "concurrent.futures.process", "rosbags", "calibrate.io.bag"):
        assert module not in loaded, module


def test_no_module_of_calibrate_imports_matplotlib_and_the_reports_leave_it_unloaded():
    """Every picture is SVG written directly (calibrate.io.svg); matplotlib is at most a bench/ dependency."""
    import ast
    from pathlib import Path

    import calibrate

    package = Path(calibrate.__file__).parent
    importers = []
    for path in sorted(package.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            importers += [f"{path.relative_to(package)}: {name}" for name in names if name.split(".")[0] == "matplotlib"]
    assert importers == []
    code = """
import json, sys
import calibrate.arm.report, calibrate.arm.batch, calibrate.hand.report, calibrate.observe.track_outputs
print(json.dumps(sorted(sys.modules)))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "matplotlib" not in json.loads(done.stdout)


@pytest.mark.parametrize("name", ["calibrate", "calibrate.arm", "calibrate.hand", "calibrate.ik", "calibrate.observe",
                                  "calibrate.simulate"])
def test_every_exported_name_resolves_and_is_listed(name):
    import importlib

    package = importlib.import_module(name)
    assert package.__all__
    for exported in package.__all__:
        value = getattr(package, exported)
        assert value is not None
        assert exported in dir(package)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        package.not_a_name


def test_star_import_and_subpackages_by_attribute():
    namespace: dict = {}
    exec("from calibrate import *", namespace)
    assert callable(namespace["calibrate_arm"]) and callable(namespace["track_hand"])
    import calibrate

    assert callable(calibrate.simulate.simulate_arm)               # a subpackage by attribute


def test_a_name_its_own_submodule_shares_stays_the_function():
    """calibrate.arm exports validate and compensate, functions of the modules of those names: importing the
    modules (as the commands do) must not turn the names into modules."""
    code = """
import calibrate.arm.validate, calibrate.arm.compensate
import calibrate, calibrate.arm
from calibrate.arm import validate, compensate
print(callable(validate), callable(compensate), callable(calibrate.validate), callable(calibrate.arm.compensate))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["True"] * 4


def test_submodules_are_attributes_of_their_packages():
    """As when every package imported its modules eagerly: ``calibrate.errors``, ``calibrate.io.svg``, ..."""
    code = """
import calibrate
print(calibrate.errors.__name__, calibrate.version.__name__, calibrate.arm.pipeline.__name__, calibrate.io.svg.__name__,
      calibrate.kinematics.urdf_chain.__name__, calibrate.estimation.median.__name__, calibrate.observe.track.__name__)
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["calibrate.errors", "calibrate.version", "calibrate.arm.pipeline", "calibrate.io.svg",
                                   "calibrate.kinematics.urdf_chain", "calibrate.estimation.median",
                                   "calibrate.observe.track"]
