"""The loop nodes' CPU per step from the launcher's /proc samples (nnac_ros.ros.launch.cpu_per_step)
and how nnac bench realtime prints it."""
import pytest

from nnac_ros.bench.network import _cpu_columns, _cpu_text
from nnac_ros.ros.launch import cpu_per_step


def test_cpu_per_step_is_the_samples_difference_over_the_steps():
    samples = {"plant_node": {"step0": (1.0, 0.5), "last": (4.0, 1.5)}, "controller_node": {"last": (2.0, 1.0)}}
    got = cpu_per_step(samples, 10000)
    assert list(got) == ["plant_node"]          # a node without a sample at step 0 has no figure
    c = got["plant_node"]
    assert c["cpu_s"] == pytest.approx(4.0) and c["user_us"] == pytest.approx(300.0)
    assert c["system_us"] == pytest.approx(100.0) and c["per_step_us"] == pytest.approx(400.0)
    assert cpu_per_step(samples, 0) == {}


def test_the_bench_line_and_columns_of_the_cpu_per_step():
    cpu = cpu_per_step({"plant_node": {"step0": (0.0, 0.0), "last": (2.0, 0.5)},
                        "controller_node": {"step0": (0.0, 0.0), "last": (1.5, 0.5)}}, 10000)
    assert _cpu_text(cpu) == ("; CPU per step controller_node 200 us (user 150, system 50), plant_node 250 us "
                              "(user 200, system 50)")
    assert _cpu_text({}) == ""
    cols = _cpu_columns([{"cpu": cpu}, {"cpu": {}}, {}])
    assert cols == {"controller_node": [pytest.approx(200.0)], "plant_node": [pytest.approx(250.0)]}


def test_the_thread_breakdown_shares_the_cpu_per_step():
    samples = {"plant_node": {"step0": (0.0, 0.0), "last": (3.0, 1.0),
                              "threads_step0": {"loop": 0.0, "dds reception": 0.0, "dds other": 0.0, "other": 0.0},
                              "threads_last": {"loop": 3.0, "dds reception": 0.5, "dds other": 0.0, "other": 0.5}}}
    t = cpu_per_step(samples, 10000)["plant_node"]["threads_us"]
    assert t == {"loop": pytest.approx(300.0), "dds reception": pytest.approx(50.0), "dds other": 0.0,
                 "other": pytest.approx(50.0)}
    assert _cpu_text(cpu_per_step(samples, 10000)) == (
        "; CPU per step plant_node 400 us (user 300, system 100; loop 300, dds reception 50, dds other 0, other 50)")


def test_thread_cpu_groups_this_process_threads():
    import os

    from nnac_ros.runtime.sched import THREAD_GROUPS, thread_cpu
    end = sum(os.times()[:2]) + 0.05
    while sum(os.times()[:2]) < end:        # bounded by the CPU it burns
        sum(i * i for i in range(10000))
    got = thread_cpu(os.getpid())
    assert set(got) == set(THREAD_GROUPS) and got["loop"] >= 0.04, got
    assert thread_cpu(2 ** 22 + 12345) is None
