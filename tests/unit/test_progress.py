"""nnac_ros.runtime.progress: a bar on a terminal, a bounded number of plain lines otherwise."""
import io

import pytest

from nnac_ros.runtime.progress import Progress


class Tty(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture(autouse=True)
def _auto_style(monkeypatch):
    monkeypatch.delenv("NNAC_PROGRESS", raising=False)


def test_plain_lines_are_few_for_thousands_of_runs():
    s = io.StringIO()
    with Progress("montecarlo robust", unit="run", lines=20, stream=s) as p:
        for k in range(1, 5001):
            p(k, 5000)
    lines = s.getvalue().splitlines()
    assert 15 <= len(lines) <= 21, lines
    assert lines[-1] == "  montecarlo robust: 5000/5000 runs"
    done = [int(ln.split(": ")[1].split("/")[0]) for ln in lines]
    assert done == sorted(done)


def test_plain_lines_for_a_few_runs_and_for_seconds():
    s = io.StringIO()
    p = Progress("sweep", stream=s)
    for k in range(1, 4):
        p(k, 3)
    assert s.getvalue().splitlines() == ["  sweep: 1/3 runs", "  sweep: 2/3 runs", "  sweep: 3/3 runs"]
    s = io.StringIO()
    p = Progress("soak", total=600.0, unit="s", lines=4, stream=s)
    for t in range(5, 601, 5):
        p(float(t))
    assert s.getvalue().splitlines() == ["  soak: 150/600 s", "  soak: 300/600 s", "  soak: 450/600 s",
                                         "  soak: 600/600 s"]


def test_bar_on_a_terminal():
    s = Tty()
    with Progress("montecarlo", stream=s) as p:
        for k in range(1, 11):
            p(k, 10)
        p.say("a figure")
    text = s.getvalue()
    assert "\r" in text and "10/10" in text and "a figure" in text


@pytest.mark.parametrize("style, tty, expect_bar, expect_lines", [
    ("off", True, False, False), ("lines", True, False, True), ("bar", False, True, False)])
def test_style_can_be_forced(monkeypatch, style, tty, expect_bar, expect_lines):
    monkeypatch.setenv("NNAC_PROGRESS", style)
    s = Tty() if tty else io.StringIO()
    with Progress("x", stream=s) as p:
        p(1, 2)
        p(2, 2)
    text = s.getvalue()
    assert ("\r" in text) == expect_bar
    assert ("  x: 2/2 runs\n" in text) == expect_lines


def test_say_prints_to_the_given_file_without_a_bar():
    s, f = io.StringIO(), io.StringIO()
    p = Progress("x", stream=s)
    p.say("hello", file=f)
    assert f.getvalue() == "hello\n" and s.getvalue() == ""
