"""Independent pieces of work on the machine's cores, by threads, with results in order.

The refinement's large steps split into independent pieces, the blocks of frames whose Jacobian it
assembles and whose residuals it evaluates. Their numpy work (large array operations and BLAS
products) releases the interpreter lock, so threads run them side by side on the cores (work made
of small numpy calls, such as the sweeps' cleaning and fits, only contends for the lock and runs
slower on threads). The pieces' results are consumed in their order, so every sum is made in the
same order as with one thread and the numbers do not depend on the number of workers.

:func:`ordered_map` keeps at most ``workers() + 1`` pieces in flight (a refinement's block holds
tens of megabytes of columns), runs nested calls inline (a piece that maps again never waits on
the pool it runs in) and, while threads work, holds the BLAS libraries loaded in the process at
one thread each (two threaded products on two cores would oversubscribe them).

The number of workers: ``CALIBRATE_THREADS`` when set (1 runs everything in the calling
thread), else the cores this process may use. A batch's worker processes set 1
(:func:`set_workers`): they already use the cores.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections import deque
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from concurrent.futures import ThreadPoolExecutor

_override: int | None = None
_inside = threading.local()
_pools: dict[int, ThreadPoolExecutor] = {}
_lock = threading.Lock()


def _after_fork() -> None:
    """A forked child has none of its parent's threads: it starts pools of its own."""
    global _lock, _blas_lock
    _pools.clear()
    _lock = threading.Lock()
    _blas_lock = threading.Lock()


os.register_at_fork(after_in_child=_after_fork)


def set_workers(count: int | None) -> None:
    """Use ``count`` threads from now on in this process (None: back to the default)."""
    global _override
    _override = None if count is None else max(int(count), 1)


def workers() -> int:
    """Threads :func:`ordered_map` uses: :func:`set_workers`, else ``CALIBRATE_THREADS``, else the usable cores."""
    if _override is not None:
        return _override
    text = os.environ.get("CALIBRATE_THREADS", "").strip()
    if text:
        try:
            return max(int(text), 1)
        except ValueError:
            pass
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # not on Linux
        return max(os.cpu_count() or 1, 1)


def _pool(count: int) -> ThreadPoolExecutor:
    from concurrent.futures import ThreadPoolExecutor  # on first use: a command that never threads does not pay 3 ms

    with _lock:
        if count not in _pools:
            _pools[count] = ThreadPoolExecutor(max_workers=count, thread_name_prefix="calibrate")
        return _pools[count]


@contextlib.contextmanager
def blas_one_thread():
    """The BLAS libraries loaded in the process on one thread each, for a ``with`` block.

    Unlike :func:`calibrate.estimation.threads.one_blas_thread` it does not load scipy (a command
    that never uses it does not pay its import); a BLAS library loaded inside the block keeps its
    own setting. The setting is the process's, and threadpoolctl lets only one thread change it
    (an OpenBLAS without OpenMP: the first to set it; another thread's calls do nothing), so the
    limit is set from the main thread only: blocks there that overlap (an abandoned generator, a
    nested map) share one limit, set by the first to enter and lifted by the last to leave. In
    another thread (a library user calibrating on threads) the block changes nothing.
    """
    global _holders, _limiter
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    with _blas_lock:
        if _holders == 0:
            try:
                from threadpoolctl import threadpool_limits
                _limiter = threadpool_limits(limits=1, user_api="blas")
            except ImportError:  # a dependency; without it the products may oversubscribe the cores
                _limiter = None
        _holders += 1
    try:
        yield
    finally:
        with _blas_lock:
            _holders -= 1
            if _holders == 0 and _limiter is not None:
                _limiter.restore_original_limits()
                _limiter = None


_blas_lock = threading.Lock()
_holders = 0
_limiter = None


def _run(function, item):
    _inside.active = True
    try:
        return function(item)
    finally:
        _inside.active = False


def ordered_map(function, items, threads: bool = True):
    """``function(item)`` for every item, yielded in the items' order (a generator).

    With one worker, inside another :func:`ordered_map`'s piece, for fewer than two items, or
    without ``threads`` (the caller's work is too small to gain from them), everything runs in
    the calling thread. An exception of a piece is raised when its turn to be yielded comes (the
    pieces after it may have run; their results are dropped).
    """
    items = list(items)
    count = workers()
    if count <= 1 or len(items) < 2 or not threads or getattr(_inside, "active", False):
        for item in items:
            yield function(item)
        return
    pool = _pool(count)
    with blas_one_thread():
        pending: deque = deque()
        queue = iter(items)
        try:
            for item in queue:
                pending.append(pool.submit(_run, function, item))
                if len(pending) > count:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for future in pending:             # an exception or an abandoned generator: cancel what has not started
                future.cancel()
            for future in pending:
                if not future.cancelled():
                    with contextlib.suppress(Exception):
                        future.result()       # wait for running pieces before the BLAS limit is lifted
