"""ordered_map: results in order, bounded pieces in flight, nested calls inline, errors in turn; the
refinement's sums do not depend on the number of threads."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from calibrate import parallel
from calibrate.parallel import ordered_map, set_workers, workers


@pytest.fixture
def two_workers():
    set_workers(2)
    yield
    set_workers(None)


def test_results_come_in_the_items_order_whatever_finishes_first(two_workers):
    def slow_first(i):
        time.sleep(0.05 if i == 0 else 0.0)
        return i * i

    assert list(ordered_map(slow_first, range(7))) == [i * i for i in range(7)]


def test_pieces_run_on_other_threads_and_at_most_workers_plus_one_are_in_flight(two_workers):
    """A slow consumer: no piece is started more than workers + 1 ahead of the one being consumed."""
    names, started, lock = set(), [], threading.Lock()

    def piece(i):
        with lock:
            started.append(i)
            names.add(threading.current_thread().name)
        return i

    consumed = []
    for value in ordered_map(piece, range(12)):
        time.sleep(0.02)                        # the workers are idle meanwhile: only the bound holds them back
        with lock:
            assert len(started) <= value + 1 + workers() + 1, (value, started)
        consumed.append(value)
    assert consumed == list(range(12))
    assert all(name.startswith("calibrate") for name in names)


def test_a_nested_map_runs_inline_and_does_not_deadlock(two_workers):
    def outer(i):
        inner = list(ordered_map(lambda j: (threading.current_thread().name, i * 10 + j), range(3)))
        assert len({name for name, _ in inner}) == 1                 # all in the piece's own thread
        return [value for _, value in inner]

    result = []
    runner = threading.Thread(target=lambda: result.append(list(ordered_map(outer, range(4)))), daemon=True)
    runner.start()
    runner.join(30)
    assert not runner.is_alive(), "nested ordered_map deadlocked"
    assert result == [[[i * 10 + j for j in range(3)] for i in range(4)]]


def _blas_threads():
    from threadpoolctl import threadpool_info

    return sorted({info["num_threads"] for info in threadpool_info() if info["user_api"] == "blas"})


def test_pieces_run_with_one_blas_thread_and_the_setting_comes_back(two_workers):
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        inside = list(ordered_map(lambda i: _blas_threads(), range(4)))
        assert all(seen == [1] for seen in inside), inside
        assert _blas_threads() == before


def test_overlapping_limits_restore_the_setting(two_workers):
    """Limits that overlap in the main thread (an outer block left before a generator abandoned inside it is
    closed) share one: BLAS gets its own setting back (threadpoolctl alone restores what each saw on entry, and
    the generator restored the outer one's limit, one thread, for the rest of the process). Two other threads
    calibrating at once change nothing (threadpoolctl lets one thread only set the limit)."""
    from threadpoolctl import threadpool_limits

    from calibrate.parallel import blas_one_thread

    with threadpool_limits(limits=2, user_api="blas"):     # (the tests' own default is one thread: conftest)
        outer = blas_one_thread()
        outer.__enter__()
        generator = ordered_map(lambda i: _blas_threads(), range(5))
        assert next(generator) == [1]
        outer.__exit__(None, None, None)                    # left first, while the generator is still inside
        assert _blas_threads() == [1]
        del generator
        import gc

        gc.collect()
        assert _blas_threads() == [2]

        def calibrating():
            with blas_one_thread():
                list(ordered_map(lambda i: i, range(6)))

        threads = [threading.Thread(target=calibrating) for _ in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(20)
        assert _blas_threads() == [2]


def test_an_error_is_raised_in_its_turn(two_workers):
    def piece(i):
        if i == 2:
            raise ValueError("piece 2")
        return i

    seen = []
    with pytest.raises(ValueError, match="piece 2"):
        for value in ordered_map(piece, range(6)):
            seen.append(value)
    assert seen == [0, 1]


def test_one_worker_runs_in_the_calling_thread():
    set_workers(1)
    try:
        names = list(ordered_map(lambda i: threading.current_thread().name, range(3)))
    finally:
        set_workers(None)
    assert names == [threading.current_thread().name] * 3


def test_without_threads_the_pieces_run_in_the_calling_thread(two_workers):
    here = threading.current_thread().name
    assert list(ordered_map(lambda i: threading.current_thread().name, range(4), threads=False)) == [here] * 4
    assert set(ordered_map(lambda i: threading.current_thread().name, range(4))) != {here}


def test_the_environment_sets_the_workers(monkeypatch):
    monkeypatch.setattr(parallel, "_override", None)
    monkeypatch.setenv("CALIBRATE_THREADS", "3")
    assert workers() == 3
    monkeypatch.setenv("CALIBRATE_THREADS", "1")
    assert workers() == 1


def test_normal_equations_are_the_same_with_one_and_two_threads():
    """Block shares are added in the blocks' order: bit for bit the same system (BLAS on one thread)."""
    from calibrate.arm.model import Extras, FrameSet, SessionModel
    from calibrate.arm.normal import normal_equations
    from calibrate.kinematics.chain import load_model
    from calibrate.kinematics.dh import dh_chain_rows
    from calibrate.parallel import blas_one_thread

    rng = np.random.default_rng(3)
    rows, _ = dh_chain_rows(load_model("ur5"), np.radians([20.0, -70.0, 80.0, -100.0, -90.0, 30.0]))
    frames_per_group, n = 700, len(rows)
    moving = np.repeat(np.arange(n), frames_per_group)
    configurations = np.tile(rng.uniform(-0.3, 0.3, n), (len(moving), 1))
    links = np.array([1, 2, 2, 3, 4, 5, 6, 6])
    observations = rng.normal(size=(len(moving), len(links), 3))
    observations[rng.random(observations.shape[:2]) < 0.02] = np.nan
    fs = FrameSet(observations=observations, configurations=configurations, moving=moving,
                  pinned=np.zeros(len(moving), bool), groups=moving.copy(), group_names=tuple(f"g{g}" for g in range(n)))
    model = SessionModel(rows, {(0, "d"), (0, "theta")}, fs, links, Extras(offsets=((1, 0),), shifts=((2, 2),)))
    p = model.parameters(rows, np.eye(4), rng.normal(scale=0.1, size=(len(links), 3)),
                         rng.uniform(-1, 1, len(moving)))
    mask = np.isfinite(observations).all(axis=2)
    residual = np.where(mask[..., None], rng.normal(size=observations.shape), 0.0)
    dg = rng.normal(size=model.G)
    for min_run in (1, 10 ** 9):                     # the sweeps from their moments; from their dense columns
        systems = []
        for count in (1, 2):
            set_workers(count)
            try:
                with blas_one_thread():
                    systems.append(normal_equations(model, p, residual, mask, block_frames=256, min_run=min_run))
            finally:
                set_workers(None)
        one, two = systems
        assert np.array_equal(one.schur, two.schur) and np.array_equal(one.rhs, two.rhs)
        assert np.array_equal(one.d, two.d) and np.array_equal(one.gt, two.gt)
        assert callable(one.b) == (min_run == 1)
        assert np.array_equal(one.b(dg), two.b(dg)) if min_run == 1 else np.array_equal(one.b, two.b)


def test_a_forked_child_maps_with_pools_of_its_own(two_workers):
    """A pool made before a fork has no threads in the child: the child must not wait on it."""
    import multiprocessing

    assert list(ordered_map(lambda i: i, range(4))) == [0, 1, 2, 3]      # the parent's pool exists
    context = multiprocessing.get_context("fork")
    with context.Pool(1) as pool:
        result = pool.apply_async(_map_in_child).get(timeout=30)
    assert result == [0, 2, 4, 6]


def _map_in_child():
    set_workers(2)
    return list(ordered_map(lambda i: 2 * i, range(4)))
