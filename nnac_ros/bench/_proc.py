"""Child processes of the benchmarks: they die with their parent and are always reaped."""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys

from nnac_ros.runtime.sched import libc  # prctl looked up, loaded before any fork

PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int = 0) -> None:
    """SIGTERM this process when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``)."""
    with contextlib.suppress(Exception):
        libc().prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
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
    libc().prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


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
    libc()         # loaded before the fork
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL,
                             preexec_fn=_pdeathsig_kill) for _ in range(k)]
