"""``nnac bench floor`` and the floor beside ``nnac bench realtime``: bad inputs exit 2
with one line before anything starts; the measurement returns consistent figures (no
speed is asserted: a shared machine) and reaps both of its processes."""

import pytest

from helpers import child_pids, run_cli

BAD = [
    (["bench", "floor", "--td", "0"], "--td"),
    (["bench", "floor", "--td", "2"], "--td"),
    (["bench", "floor", "--td", "abc"], "--td"),
    (["bench", "floor", "--td", "nan"], "--td"),
    (["bench", "floor", "--td", "0.00001"], "--td"),
    (["bench", "floor", "--runs", "0"], "--runs"),
    (["bench", "floor", "--duration", "0"], "--duration"),
    (["bench", "realtime", "--td", "0"], "--td"),
    (["bench", "realtime", "--td", "-0.001"], "--td"),
    (["bench", "realtime", "--td", "inf"], "--td"),
]


@pytest.mark.parametrize("argv, name", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_and_exit_2(argv, name):
    code, out, err = run_cli(argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, (code, out, err)
    assert len(lines) == 1, err
    assert name in lines[0] and lines[0].startswith("nnac"), lines[0]
    if name == "--td":
        assert ">= 0.0001 and <= 1" in lines[0], lines[0]      # the allowed range
    assert "Traceback" not in out + err


def test_measure_floor_refuses_a_bad_period():
    from nnac_ros.bench.floor import measure_floor
    with pytest.raises(ValueError, match="td"):
        measure_floor(0.0, 1.0)
    with pytest.raises(ValueError, match="loop"):
        measure_floor(0.002, 1.0, loop="fastloop")


def test_sleep_lateness_is_measured():
    from nnac_ros.bench.floor import sleep_lateness
    r = sleep_lateness(0.002, 0.1)
    assert r["ticks"] == 50
    assert 0.0 <= r["sleep_late_p50_ms"] <= r["sleep_late_p99_ms"] <= r["sleep_late_max_ms"]


@pytest.mark.slow
@pytest.mark.parametrize("td, loop", [(0.002, "events"), (0.001, "events"), (0.002, "rclpy")])
def test_floor_measures_and_reaps_its_processes(td, loop):
    from nnac_ros.bench.floor import floor_line, measure_floor
    f = measure_floor(td, 1.0, sleep_s=0.2, priority="normal", loop=loop)
    assert f["loop"] == loop
    n = round(1.0 / td)
    assert f["ticks"] == n and 0 <= f["answered"] <= n
    assert f["answered_pct"] == pytest.approx(100.0 * f["answered"] / n)
    assert f["td_ms"] == pytest.approx(td * 1e3)
    assert f["handshake_s"] > 0
    if f["answered"]:
        assert 0 < f["rtt_p50_ms"] <= f["rtt_p99_ms"] <= f["rtt_max_ms"] < td * 1e3   # answered before the next tick
    assert 0.0 <= f["sleep_late_p50_ms"] <= f["sleep_late_p99_ms"] <= f["sleep_late_max_ms"]
    assert f"Td = {td * 1e3:g} ms" in floor_line(f)
    assert child_pids("nnac_ros.bench.floor") == []
