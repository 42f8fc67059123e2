"""``nnac launch`` without a bag, through the node network: its result line is the one a
recorded run's analysis gives, and ``--timing`` prints the result and where the run's wall
time went (the phases from events: tests/unit/test_launch_timing.py)."""
import io
import re
from contextlib import redirect_stderr, redirect_stdout

import pytest

from nnac_ros import interface as I


@pytest.mark.slow
def test_launch_without_a_bag_ends_with_the_result_line_of_a_recorded_run(tmp_path):
    """The plant's own metrics (no recorder) give the very line the bag's analysis gives."""
    from nnac_ros.cli.main import main
    lines = {}
    for name, extra in (("bag", ["--bag", str(tmp_path / "bag")]), ("no-bag", ["--no-bag"])):
        out, err = io.StringIO(), io.StringIO()
        with redirect_stdout(out), redirect_stderr(err):
            code = main(["launch", "--duration", "6", *extra])
        assert code == 0, out.getvalue() + err.getvalue()
        lines[name] = [ln for ln in out.getvalue().splitlines() if ln.startswith("result:")]
    assert len(lines["bag"]) == 1 and lines["bag"][0].startswith("result: tracked; RMS(e) last 5 s ")
    assert lines["no-bag"] == lines["bag"]


@pytest.mark.slow
def test_launch_no_bag_timing_prints_result_and_phases():
    from nnac_ros.cli.main import main
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["launch", "--duration", "0.2", "--no-bag", "--timing"])
    text = out.getvalue()
    assert code == 0, text + err.getvalue()
    assert re.search(r"^result: tracked; RMS\(e\) t = 0-0\.2 s, the whole run ", text, re.MULTILINE), text
    run = [ln for ln in text.splitlines() if ln.startswith("timing run:")]
    assert len(run) == 1 and "to step 0" in run[0] and "stepping" in run[0], text
    for node in I.LOOP_NODES:
        line = next(ln for ln in text.splitlines() if ln.startswith(f"timing {node}:"))
        got = [float(x) for x in re.findall(r"(?:first log line|ready|step 0|exit) ([\d.]+) s", line)]
        assert got and got[-1] == max(got), line      # it exits after every other phase
