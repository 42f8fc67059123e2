"""Child processes of the benchmarks: they die with their parent and are always reaped."""
from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import signal
import subprocess
import sys

PR_SET_PDEATHSIG = 1


@functools.cache
def _libc():
    """The C library with ``prctl`` looked up, loaded at first use (not at import) and before
    a fork: the pre-exec hook only calls into it (no dynamic loading between fork and exec
    in a threaded process)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl      # noqa: B018  (ctypes caches a function at its first look-up)
    return libc


def die_with_parent(parent_pid: int = 0) -> None:
    """SIGTERM this process when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``)."""
    with contextlib.suppress(Exception):
        _libc().prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if parent_pid and os.getppid() != parent_pid:   # the parent was already gone
        os._exit(0)


def serve_until(end, turn, stopped, parent_pid: int = 0) -> int:
    """A child's loop: ``turn()`` until ``stopped()`` or the parent ``parent_pid`` is gone
    (a signal or rclpy's shutdown end it quietly); then ``end.close()`` and rclpy shut
    down.  Returns 0, the child's exit status."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    try:
        while not stopped() and not (parent_pid and os.getppid() != parent_pid):
            turn()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        end.close()
        with contextlib.suppress(Exception):
            rclpy.try_shutdown()
    return 0


def _pdeathsig_kill() -> None:
    _libc().prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def reap(proc: subprocess.Popen, grace: float = 2.0) -> None:
    """Wait ``grace`` s for ``proc`` (it was told to stop), then SIGTERM, then SIGKILL."""
    if proc.poll() is not None:
        return
    if grace > 0:
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=grace)
            return
    proc.terminate()
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=max(grace, 1.0))
        return
    proc.kill()
    proc.wait()


def busy_loops(k: int) -> list:
    """``k`` processes that keep a core busy at normal priority; the caller kills them,
    and they die with it (PR_SET_PDEATHSIG)."""
    _libc()         # loaded before the fork
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL,
                             preexec_fn=_pdeathsig_kill) for _ in range(k)]
