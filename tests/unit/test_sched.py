"""Scheduling of the loop's nodes without ROS (nnac_ros.runtime.sched): SCHED_FIFO on the
calling thread alone, threads made later back at SCHED_OTHER, the one line where the
policy is refused, CPU and CPU-time helpers, the NNAC_RT_* settings."""
import ctypes
import os
import subprocess
import sys
import threading

import pytest

from helpers import without_rt
from nnac_ros.runtime import sched, settings


def _python(code: str, preexec=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                          preexec_fn=preexec)


ENTER = """
import os, threading
from nnac_ros.runtime import sched
got, line = sched.enter_realtime(50, cpu=0, lock_memory=False, dds_priority=0)
later = []
t = threading.Thread(target=lambda: later.append(os.sched_getscheduler(0)))
t.start(); t.join()
print(got)
print(line)
print(sched.priority_of(os.getpid(), 100000))
print(later[0] == os.SCHED_OTHER, os.sched_getaffinity(0) == {0})
"""


def test_the_loop_thread_alone_goes_fifo_and_later_threads_start_at_other():
    line, fifo, _ = sched.refusal(50, False)
    p = _python(ENTER)
    assert p.returncode == 0, p.stderr
    out = p.stdout.splitlines()
    if fifo:        # (root, CI)
        assert out == ["SCHED_FIFO 50, CPU 0", "None", "FIFO 50", "True True"], out
    else:
        assert out[0] == "nice, CPU 0" and out[1] == line and out[3] == "True True", out
    assert os.sched_getscheduler(0) == os.SCHED_OTHER       # this process untouched


def test_without_the_capability_one_line_says_what_to_grant_and_the_thread_stays_other():
    p = _python(ENTER, preexec=without_rt)
    assert p.returncode == 0, p.stderr
    got, line, prio, rest = p.stdout.splitlines()
    assert got == "nice, CPU 0" and prio != "FIFO 50" and rest == "True True"
    assert line.startswith("--priority rt: SCHED_FIFO 50 refused (") and "rtprio limit 0" in line
    assert "--cap-add=sys_nice --ulimit rtprio=99 --ulimit memlock=-1" in line and line.endswith("runs at nice")


def test_the_fifo_probe_leaves_the_calling_thread_as_it_was():
    before = os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0)
    sched.fifo_refusal(50)
    assert (os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0)) == before


def test_a_cpu_outside_the_affinity_is_refused_naming_the_allowed():
    allowed = sorted(os.sched_getaffinity(0))
    assert sched.check_cpu(allowed[0]) == allowed[0] and sched.check_cpu(None) is None
    with pytest.raises(ValueError, match=f"CPU 1023 is not one this process may run on; allowed: {allowed[0]}"):
        sched.check_cpu(1023)


def test_cpu_times_grow_with_work_and_are_none_for_a_gone_process():
    u0, s0 = sched.cpu_times(os.getpid())
    end = u0 + s0 + 0.05
    while sum(sched.cpu_times(os.getpid())) < end:      # bounded by the CPU it burns
        sum(i * i for i in range(10000))
    p = subprocess.run(["true"])
    assert p.returncode == 0 and sched.cpu_times(2 ** 22 + 12345) is None


def test_dds_reception_threads_are_found_by_name():
    ready, done = threading.Event(), threading.Event()

    def named():
        ctypes.CDLL(None).prctl(15, b"dds.shm.7411", 0, 0, 0)      # PR_SET_NAME
        ready.set()
        done.wait(10)

    t = threading.Thread(target=named)
    t.start()
    try:
        assert ready.wait(10)
        assert t.native_id in sched.dds_reception_threads()
    finally:
        done.set()
        t.join()


def test_rt_settings_defaults_and_values():
    assert (settings.rt_priority({}), settings.rt_cpu({}), settings.rt_lock_memory({})) == (0, None, True)
    assert settings.rt_dds_priority({}) is None
    env = {"NNAC_RT_PRIORITY": "60", "NNAC_RT_CPU": "1", "NNAC_RT_LOCK_MEMORY": "off", "NNAC_RT_DDS_PRIORITY": "0"}
    assert (settings.rt_priority(env), settings.rt_cpu(env), settings.rt_lock_memory(env),
            settings.rt_dds_priority(env)) == (60, 1, False, 0)


@pytest.mark.parametrize("argv, words", [(["--rt-priority", "0"], ("--rt-priority", "integer >= 1 and <= 99")),
                                         (["--rt-priority", "high"], ("--rt-priority", "'high'")),
                                         (["--rt-cpu", "-1"], ("--rt-cpu", "integer >= 0 and <= 1023"))])
def test_the_rt_flags_refuse_bad_values_in_one_line(argv, words):
    from helpers import run_cli
    code, out, err = run_cli(["launch", "--priority", "rt", *argv])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1, (code, err)
    assert lines[0].startswith("nnac launch: error:") and "Traceback" not in out + err
    for w in words:
        assert w in lines[0], lines[0]
