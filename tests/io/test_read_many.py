"""Several C3D files read by isolated children, one per core side by side (issue 14): the same captures
as one child per file, one process start per core, and a damaged file among them still named in the error."""

from __future__ import annotations

import numpy as np
import pytest
from c3d_bytes import c3d_bytes

from calibrate.errors import CaptureFormatError
from calibrate.io import c3d as c3d_module
from calibrate.io.c3d import read_c3d, read_c3ds
from calibrate.io.reader import read_captures
from calibrate.parallel import set_workers


def _files(tmp_path, count=3):
    paths = []
    for k in range(count):
        points = np.random.default_rng(k).uniform(-900.0, 900.0, (40 + 10 * k, 2 + k, 3))
        points[5, 0] = np.nan
        path = tmp_path / f"take{k}.c3d"
        path.write_bytes(c3d_bytes(points, labels=[f"M{k}{m}" for m in range(2 + k)]))
        paths.append((path, points))
    return paths


def _children(monkeypatch):
    """Count the isolated children (one process each) the C3D reader starts."""
    started = []
    alone, together = c3d_module.run_isolated, c3d_module.run_isolated_together

    def one(*args, **kwargs):
        started.append(1)
        return alone(*args, **kwargs)

    def several(calls):
        started.extend([1] * len(calls))
        return together(calls)

    monkeypatch.setattr(c3d_module, "run_isolated", one)
    monkeypatch.setattr(c3d_module, "run_isolated_together", several)
    return started


@pytest.fixture(params=[1, 2], ids=["one core", "two cores"])
def cores(request):
    set_workers(request.param)
    yield request.param
    set_workers(None)


def test_one_child_per_core_reads_every_file_as_read_c3d_does(tmp_path, monkeypatch, cores):
    files = _files(tmp_path)
    started = _children(monkeypatch)
    together = read_c3ds([path for path, _ in files])
    assert len(started) == cores
    for (path, points), capture in zip(files, together):
        alone = read_c3d(path)
        assert capture.labels == alone.labels and capture.warnings == alone.warnings
        np.testing.assert_array_equal(capture.positions, alone.positions)
        np.testing.assert_allclose(capture.positions, points * 1e-3, rtol=1e-6)  # float32 in the file
        assert np.isnan(capture.positions[5, 0]).all()
    assert len(started) == cores + len(files)


def test_a_damaged_file_among_several_is_named(tmp_path, monkeypatch, cores):
    files = [path for path, _ in _files(tmp_path)]
    original = c3d_module._extract

    def library_fails_on_take1(path, plan=None):    # what the C3D library does on a file it cannot parse
        if path.name == "take1.c3d":
            raise RuntimeError("the C3D library gave up")
        return original(path, plan)

    monkeypatch.setattr(c3d_module, "_extract", library_fails_on_take1)
    started = _children(monkeypatch)
    with pytest.raises(CaptureFormatError, match="take1.c3d: not a readable C3D file"):
        read_c3ds(files)
    assert len(started) == cores + 2   # the shared children, then take0 and take1 alone
    cut = files[2].read_bytes()[:600]
    files[2].write_bytes(cut)       # refused before any child: the parameter section is cut
    with pytest.raises(CaptureFormatError, match="take2.c3d: the file ends inside its parameter section"):
        read_captures(files[::-1])


def test_read_captures_keeps_the_order(tmp_path):
    files = [path for path, _ in _files(tmp_path)]
    captures = read_captures(files[::-1])
    assert [c.labels[0] for c in captures] == ["M20", "M10", "M00"]
