"""Keep freed memory in the process while ``calibrate hand`` calibrates (glibc only; elsewhere nothing changes).

Every Levenberg-Marquardt try of the hand fit allocates and frees arrays of 1-15 MB (the per-frame
blocks of 1800 frames). glibc's malloc gives such blocks back to the system when they are freed
(``munmap``, or trimming the heap's top) and takes them again on the next allocation, which then
page-faults over every page: on an 1800-frame session 290,000-350,000 page faults, 1.3-2 s of
system time, a fifth of the command. :func:`kept_heap` raises the two thresholds (blocks up to
32 MB come from the heap, and the heap is not trimmed) for the duration of a ``with`` block, then
sets glibc's defaults back and returns the free memory (``malloc_trim``). Faults fall to about
50,000. No number changes: only where the memory comes from. The setting is the whole process's, and
setting a threshold turns off glibc's own adjustment of it for the rest of the process: the command
line uses it (a process that ends with the command), the library's ``calibrate_hand`` does not.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util

#: mallopt's parameters (malloc.h)
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: blocks up to this size come from the heap (glibc's largest mmap threshold on 64-bit systems)
_MMAP_THRESHOLD = 32 << 20
#: the heap's top is not given back while the block runs
_TRIM_THRESHOLD = 1 << 30
#: glibc's defaults, set back afterwards
_DEFAULT = 128 << 10


def _glibc():
    """The C library when it is glibc (has ``mallopt`` and ``malloc_trim``), else None."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.gnu_get_libc_version      # glibc's own symbol: musl and macOS have mallopt with other meanings or none
        return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None
    except (OSError, AttributeError):
        return None


@contextlib.contextmanager
def kept_heap():
    """A context in which freed memory stays in the process (see the module docstring)."""
    libc = _glibc()
    if libc is None or not (libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD) and
                            libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD)):
        yield
        return
    try:
        yield
    finally:
        libc.mallopt(_M_MMAP_THRESHOLD, _DEFAULT)
        libc.mallopt(_M_TRIM_THRESHOLD, _DEFAULT)
        libc.malloc_trim(0)
