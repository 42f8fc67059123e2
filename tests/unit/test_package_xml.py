"""package.xml declares every ROS package the code imports, so that rosdep and colcon see
the package's real dependencies; the check reads the imports, so the list cannot drift.

A ROS package is one the ament index knows (``share/ament_index/resource_index/packages``
on AMENT_PREFIX_PATH and in this environment, where the ros wheels install theirs)."""
import ast
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory, get_packages_with_prefixes

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "nnac_ros"
SHIPPED = ("nnac_ros", "plant_node", "controller_node", "reference_node")    # installed: exec_depend
AROUND = ("tests", "benchmarks", "examples")                                # not installed: test_depend will do


@pytest.fixture
def ros_packages(monkeypatch):
    """The names of the ROS packages of this environment's ament index (not this one)."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join(
        p for p in (os.environ.get("AMENT_PREFIX_PATH", ""), sys.prefix) if p))
    names = set(get_packages_with_prefixes()) - {PACKAGE}
    assert "rclpy" in names and "std_msgs" in names, "the ros wheels' ament index was not found"
    return names


def manifest(path=ROOT / "package.xml") -> dict[str, set[str]]:
    """The dependencies of a package.xml by kind (exec_depend, test_depend, ...)."""
    deps: dict[str, set[str]] = {}
    for el in ET.parse(path).getroot():
        if el.tag.endswith("depend"):
            deps.setdefault(el.tag, set()).add(el.text.strip())
    return deps


def imported_top_levels(dirs) -> dict[str, set[str]]:
    """Top-level module name -> the files importing it (absolute imports, at any depth:
    the nodes import rclpy inside functions too)."""
    found: dict[str, set[str]] = {}
    for d in dirs:
        for f in sorted((ROOT / d).rglob("*.py")):
            for node in ast.walk(ast.parse(f.read_text(), str(f))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for n in names:
                    found.setdefault(n.split(".")[0], set()).add(str(f.relative_to(ROOT)))
    return found


def test_manifest_names_the_package_and_its_build_type():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("export/build_type") == "ament_python"
    import tomllib  # Python 3.11+ (as tests/nodes/test_ros2_run_layout.py)
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert root.findtext("version") == proj["project"]["version"]


def test_every_ros_package_the_shipped_code_imports_is_an_exec_depend(ros_packages):
    deps = manifest()
    runtime = deps.get("exec_depend", set()) | deps.get("depend", set())
    used = {m: files for m, files in imported_top_levels(SHIPPED).items() if m in ros_packages}
    assert {"rclpy", "std_msgs", "diagnostic_msgs", "builtin_interfaces"} <= set(used)   # the scan sees them
    missing = {m: sorted(files) for m, files in used.items() if m not in runtime}
    assert not missing, f"package.xml lacks <exec_depend> for: {missing}"


def test_every_ros_package_tests_and_benchmarks_import_is_declared(ros_packages):
    deps = manifest()
    declared = deps.get("exec_depend", set()) | deps.get("depend", set()) | deps.get("test_depend", set())
    used = {m: files for m, files in imported_top_levels(AROUND).items() if m in ros_packages}
    assert "ament_index_python" in used
    missing = {m: sorted(files) for m, files in used.items() if m not in declared}
    assert not missing, f"package.xml lacks <test_depend> (or <exec_depend>) for: {missing}"


def test_every_declared_dependency_is_a_ros_package_of_this_environment(ros_packages):
    """No stale or misspelt name: each is in the index (python3-pytest is a rosdep key of
    pytest, which pip installs)."""
    deps = manifest()
    names = set().union(*deps.values()) - {"python3-pytest"}
    unknown = sorted(names - ros_packages)
    assert not unknown, f"package.xml declares what is no ROS package here: {unknown}"


def test_the_ros_wheels_of_pyproject_are_accounted_for(ros_packages):
    """Each ros-jazzy-* requirement of pyproject is an exec_depend, or a metapackage (its
    manifest only groups others, e.g. common_interfaces) one of whose members is."""
    deps = manifest()
    runtime = deps.get("exec_depend", set()) | deps.get("depend", set())
    import tomllib
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())
    wheels = [re.match(r"ros-jazzy-([a-z0-9-]+)", r) for r in proj["project"]["dependencies"]]
    ros = {m.group(1).replace("-", "_") for m in wheels if m}
    assert {"rclpy", "rmw_fastrtps_cpp"} <= ros
    for name in sorted(ros - runtime):
        members = manifest(Path(get_package_share_directory(name)) / "package.xml").get("exec_depend", set())
        assert members & runtime, f"pyproject requires ros-jazzy-{name.replace('_', '-')}, package.xml does not"
