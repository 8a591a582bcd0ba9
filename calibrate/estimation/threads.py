"""One BLAS thread while a fit works on small matrices.

The finger and hand fits multiply and factor thousands of matrices of a few tens of rows: a
threaded BLAS (OpenBLAS, MKL) wakes its threads for each of them and spends more time
synchronising than computing; on a busy machine a glove session took 313 s with the default
threading against 68 s with one thread (issue 14). :func:`one_blas_thread` limits the BLAS
libraries loaded in the process to one thread for the duration of a ``with`` block
(threadpoolctl, which changes the libraries' own setting and restores it afterwards), whatever
``OMP_NUM_THREADS`` says.

threadpoolctl limits the libraries loaded when the block starts: scipy ships its own OpenBLAS,
loaded on the first ``import scipy.linalg``, which inside the block would keep its default
threads (seen: the tracker's CPU time twice its wall time, one thread spinning). So scipy.linalg
is imported before the limit is set.
"""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def one_blas_thread():
    """A context in which the loaded BLAS libraries use one thread (no-op without threadpoolctl)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # a dependency; an installation without it only runs slower
        yield
        return
    try:
        import scipy.linalg  # noqa: F401  (loads scipy's own BLAS so that the limit covers it)
    except ImportError:
        pass
    with threadpool_limits(limits=1, user_api="blas"):
        yield
