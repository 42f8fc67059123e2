"""Unknown keys in a parameters file end a node at start-up (exit 2, one message naming
the key and the known ones), as ``nnac sim`` rejects them; under ``/**`` a parameter of
another node's schema stays allowed (rclpy gives every node the whole ``/**`` section)."""
import pytest

from helpers import run_node_with_params
from nnac_ros.core import Scenario
from nnac_ros.ros.paramdecl import ParameterError, check_unknown_overrides, ros_arg_sources


class FakeNode:
    """What check_unknown_overrides reads of an rclpy node (no ROS context needed)."""

    def __init__(self, name, overrides):
        self._name = name
        self._parameter_overrides = dict.fromkeys(overrides)

    def get_fully_qualified_name(self):
        return "/" + self._name


def _files(tmp_path, **docs):
    out = []
    for name, text in docs.items():
        f = tmp_path / f"{name}.yaml"
        f.write_text(text)
        out.append(str(f))
    return out


def test_wildcard_keys_of_another_node_are_allowed(tmp_path):
    scen = Scenario.load("robust", ["all.plant=paper"]).write(tmp_path / "p.yaml")   # plant_node's, under /**
    argv = ["controller_node", "--ros-args", "--params-file", str(scen), "-p", "use_sim_time:=true"]
    check_unknown_overrides(FakeNode("controller_node", ["plant", "td", "c", "duration", "relative_degree",
                                                         "gamma_w", "use_sim_time"]), "controller_node", argv)


@pytest.mark.parametrize("where, key", [
    ("own", "typo_x"), ("own", "gamma_w"), ("wild", "typo_y"), ("param", "typo_z"), ("param", "gamma_w")])
def test_unknown_key_is_refused(tmp_path, where, key):
    scen = str(Scenario.load("robust").write(tmp_path / "p.yaml"))
    argv = ["plant_node", "--ros-args", "--params-file", scen]
    if where == "own":
        argv += ["--params-file", *_files(tmp_path, extra=f"plant_node:\n  ros__parameters:\n    {key}: 1.0\n")]
    elif where == "wild":
        argv += ["--params-file", *_files(tmp_path, extra=f"/**:\n  ros__parameters:\n    {key}: 1.0\n")]
    else:
        argv += ["-p", f"{key}:=1.0"]
    with pytest.raises(ParameterError, match=rf"plant_node: unknown parameter\(s\) {key}.*; known: .*substeps"):
        check_unknown_overrides(FakeNode("plant_node", ["td", "plant", key]), "plant_node", argv)


def test_sources_of_overrides(tmp_path):
    f, = _files(tmp_path, a="/**:\n  ros__parameters:\n    gamma_w: 1.0\n"
                            "/plant_node:\n  ros__parameters:\n    substeps: 2\n"
                            "controller_node:\n  ros__parameters:\n    hidden: 3\n")
    own, shared = ros_arg_sources(["x", "--ros-args", "--params-file", f, "-p", "plant_node:a:=1", "-p",
                                   "other_node:b:=1", "-p", "c:=2"], "plant_node", "/plant_node")
    assert own == {"substeps", "a", "c"} and shared == {"gamma_w"}


@pytest.mark.slow
@pytest.mark.parametrize("section, key", [("plant_node", "typo_x"), ("/**", "typo_y")])
def test_node_exits_2_naming_the_unknown_key(tmp_path, section, key):
    p = run_node_with_params("plant_node", tmp_path, f"{section}:\n  ros__parameters:\n    {key}: 1\n")
    assert p.returncode == 2, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and key in lines[0] and "known:" in lines[0] and "substeps" in lines[0], p.stderr


@pytest.mark.slow
def test_node_exits_2_naming_an_all_zero_polynomial(tmp_path):
    p = run_node_with_params("controller_node", tmp_path, "controller_node:\n  ros__parameters:\n    nl_den: [0.0]\n")
    assert p.returncode == 2 and "nl_den" in p.stderr and "Traceback" not in p.stderr, p.stderr
