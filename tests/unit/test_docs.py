"""The README and docs/: a short README, links that lead somewhere, and the README's
install and test commands as CI runs them."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").is_file())
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading: lower case, punctuation dropped but ``-`` and
    ``_``, spaces as ``-``."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
    return {_anchor(h) for h in re.findall(r"^#{1,6} (.+)$", text, re.MULTILINE)}


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
    return re.findall(r"\]\(([^)\s]+)\)", text)


def test_readme_is_at_most_200_lines():
    n = len(README.read_text().splitlines())
    assert n <= 200, f"README.md has {n} lines"


def test_the_pages_are_found():
    names = {p.name for p in PAGES}
    for page in ("index.md", "architecture.md", "nodes.md", "networks.md", "plants.md", "studies.md",
                 "security.md", "benchmarks.md", "commands.md", "install.md", "mujoco.md"):
        assert page in names, page
    assert (ROOT / "docs" / "layers.png").stat().st_size > 10_000


def test_every_relative_link_resolves():
    """Every relative link of README.md and docs/*.md leads to a file of the checkout, and
    its #anchor, if any, to a heading of that file."""
    bad, seen = [], 0
    for page in PAGES:
        for link in _links(page):
            if re.match(r"[a-z]+:", link):          # https:, mailto: ...
                continue
            seen += 1
            path, _, anchor = link.partition("#")
            target = (page.parent / path).resolve() if path else page
            if not target.is_file():
                bad.append(f"{page.relative_to(ROOT)}: {link} (no file)")
            elif anchor and target.suffix == ".md" and anchor not in _anchors(target):
                bad.append(f"{page.relative_to(ROOT)}: {link} (no heading #{anchor})")
    assert seen > 50, seen
    assert not bad, "\n".join(bad)


def test_every_path_the_pages_name_exists():
    """A path of the checkout in backquotes (`nnac_ros/...`, `tests/...`, ...) names a file or
    folder that exists (a glob: at least one), so a moved module or test is caught here."""
    tops = ("nnac_ros", "tests", "examples", "bags", "report", "docs", "plant_node", "controller_node",
            "reference_node", ".ci")
    bad, seen = [], 0
    for page in PAGES:
        for path in set(re.findall(r"`((?:%s)/[\w./*-]*)`" % "|".join(map(re.escape, tops)), page.read_text())):
            seen += 1
            if not list(ROOT.glob(path.rstrip("/"))):
                bad.append(f"{page.relative_to(ROOT)}: {path}")
    assert seen > 40, seen
    assert not bad, "\n".join(bad)


def test_every_docs_page_is_linked_from_the_index_and_the_readme():
    index = {link.partition("#")[0] for link in _links(ROOT / "docs" / "index.md")}
    readme = {link.partition("#")[0] for link in _links(README)}
    for page in PAGES[1:]:
        if page.name != "index.md":
            assert page.name in index, page.name
            assert f"docs/{page.name}" in readme, page.name


def test_readme_install_and_test_commands_are_those_of_ci():
    """The README's test command is what .ci/run runs, one command a line; the quick
    start installs with pip into a python3.11 venv, as .ci/run does."""
    text, ci = README.read_text(), (ROOT / ".ci" / "run").read_text().splitlines()
    test = "pip install '.[test,mujoco]' && ruff check . && python -m pytest -q"
    assert f"```bash\n{test}\n```" in text
    at = ci.index("pip install '.[test,mujoco]'")
    assert ci[at:at + 3] == test.split(" && ")
    assert "python3.11 -m venv .venv" in "\n".join(ci)
    assert "```bash\npython3.11 -m venv .venv && . .venv/bin/activate && pip install . && nnac launch " \
           "--scenario robust\n```" in text


def test_the_docs_name_nnac_settings_only_beside_a_link_to_the_settings_page():
    """The NNAC_* settings are explained on docs/settings.md alone: every other paragraph
    that names one links there."""
    for page in PAGES:
        if page.name == "settings.md":
            continue
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
        for para in text.split("\n\n"):
            if re.search(r"NNAC_[A-Z]", para):
                assert "settings.md" in para, (page.name, para)


def test_readme_shows_the_result_line_nnac_launch_prints(tmp_path):
    """The quick start's result line, byte for byte, as ``nnac launch --scenario robust``
    prints it: the launcher's headline of the bag ``nnac sim --bag`` writes, which a lockstep
    run's bag equals bit for bit (tests/test_network.py)."""
    import subprocess
    import sys

    from nnac_ros.cli.launch import headline
    from nnac_ros.interface import EXIT_OK
    from nnac_ros.ros.launch import LaunchResult
    bag = tmp_path / "robust"
    p = subprocess.run([sys.executable, "-m", "nnac_ros.cli", "sim", "--scenario", "robust", "--bag", str(bag)],
                       capture_output=True, text=True, timeout=300, check=False)
    assert p.returncode == 0, p.stderr
    lines = headline(LaunchResult(code=EXIT_OK, reason="", summary={}, bag=str(bag), domain_id=None, wall_s=0.0), True)
    result = next(ln for ln in lines if ln.startswith("result: "))
    assert f"```text\n{result}\n```" in README.read_text(), result
