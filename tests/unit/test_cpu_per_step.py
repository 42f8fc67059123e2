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
