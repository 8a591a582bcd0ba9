"""Running a library call in a child process under a time and a memory limit.

The C3D library (ezc3d) loops, crashes or allocates without bound on some damaged files. Run
through :func:`run_isolated`, such a call costs the caller an error message saying what
happened (the time limit, the memory limit, a crash with its signal), never the process. The
child is forked where the system can (Linux, macOS), so it starts at once with the caller's
modules; its address space is capped with ``RLIMIT_AS`` at what it already uses plus the
budget (on systems without ``resource`` only the time limit applies).
"""

from __future__ import annotations

import pickle
import signal
import time

_MB = 1024 * 1024


def _address_space() -> int | None:
    """Bytes of address space this process maps now (Linux), or None where unknown."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _limit_memory(budget: int) -> int | None:
    """Cap this process's address space at its current size plus ``budget`` bytes; the cap, or None."""
    try:
        import resource
    except ImportError:
        return None
    current = _address_space()
    if current is None:
        current = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    cap = current + budget
    try:
        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        if hard != resource.RLIM_INFINITY:
            cap = min(cap, hard)
        resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    except (ValueError, OSError):
        return None
    return cap


def _child(function, args, budget: int, connection) -> None:
    import faulthandler

    faulthandler.disable()  # a crash is reported by the parent, in words
    try:
        limited = _limit_memory(budget)
        try:
            result = function(*args)
        except MemoryError:
            result = {"error": "memory", "limit": limited}
        except Exception as exc:  # reported by the caller in words, not as a traceback on stderr
            result = {"error": "exception", "message": f"{type(exc).__name__}: {exc}"}
        connection.send(result)
    except MemoryError:  # even the message could not be built
        connection.send({"error": "memory", "limit": None})
    finally:
        connection.close()


def run_isolated(function, args: tuple, *, timeout: float, memory: int) -> dict:
    """``function(*args)`` in a child process; its (picklable) result, or a dict saying why there is none.

    Parameters
    ----------
    function : callable
        Returns a picklable dict.
    timeout : float
        Seconds of wall-clock time the child may take.
    memory : int
        Bytes the child may allocate beyond what it maps when it starts.

    Returns
    -------
    dict
        The function's result; or ``{"error": "time", "limit": seconds}``,
        ``{"error": "memory", "limit": bytes or None}`` (the child hit its memory limit),
        ``{"error": "exception", "message": text}`` (the function raised), or
        ``{"error": "crash", "signal": name or None, "status": exit status}``.
    """
    return run_isolated_together([(function, args, timeout, memory)])[0]


def run_isolated_together(calls) -> list:
    """:func:`run_isolated` of every ``(function, args, timeout, memory)`` at once: one child each, side by side.

    Every child is started before any is waited for (each has its own time limit from its
    start), so several files read in parallel on several cores; results in the calls' order.
    """
    import multiprocessing

    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    started = []
    try:
        for function, args, timeout, memory in calls:
            receiver, sender = context.Pipe(duplex=False)
            process = context.Process(target=_child, args=(function, args, memory, sender), daemon=True)
            process.start()
            sender.close()
            started.append((process, receiver, time.monotonic() + timeout, timeout))
        return [_collect(process, receiver, deadline, timeout) for process, receiver, deadline, timeout in started]
    finally:
        for process, receiver, _, _ in started:
            receiver.close()
        for process, _, _, _ in started:      # an interrupt: every child still running is killed at once
            if process.is_alive():
                process.join(0.05)
                if process.is_alive():
                    process.kill()
        for process, _, _, _ in started:
            process.join(5)


def _collect(process, receiver, deadline: float, timeout: float) -> dict:
    """One child's result (see :func:`run_isolated`), waiting at most until ``deadline``."""
    if not receiver.poll(max(deadline - time.monotonic(), 0.0)):
        process.kill()
        return {"error": "time", "limit": timeout}
    try:
        return receiver.recv()
    except (EOFError, OSError, pickle.UnpicklingError):
        process.join(5)
        status = process.exitcode
        name = None
        if status is not None and status < 0:
            try:
                name = signal.Signals(-status).name
            except ValueError:
                name = f"signal {-status}"
        return {"error": "crash", "signal": name, "status": status}


def megabytes(count: int | None) -> str:
    """A byte count for messages: '1536 MB'."""
    return "an unknown amount" if count is None else f"{count / _MB:.0f} MB"
