"""controller_node as a managed (lifecycle) node, alone, through the standard lifecycle
services (``lifecycle_msgs``): with ``autostart`` (the default) it is active at once; with
``autostart:=false`` it waits unconfigured, a design that ``strict_design`` refuses fails
configure naming the condition, and configure, activate, deactivate, cleanup and
shutdown go as ROS 2 defines them.  Bad values of its new parameters are one line and
exit status 2."""
import subprocess

import pytest
from lifecycle_msgs.srv import ChangeState, GetState

from helpers import run_node_with_params

pytestmark = pytest.mark.slow      # node processes


class Lifecycle:
    """The test's clients of /controller_node/change_state and get_state."""

    def __init__(self, peer):
        self.peer = peer
        self.change = peer.node.create_client(ChangeState, "/controller_node/change_state")
        self.get = peer.node.create_client(GetState, "/controller_node/get_state")

    def _call(self, client, request):
        assert client.wait_for_service(timeout_sec=30.0), client.srv_name
        future = client.call_async(request)
        self.peer.spin_until(future.done, 30, f"the answer of {client.srv_name}")
        return future.result()

    def state(self) -> str:
        return self._call(self.get, GetState.Request()).current_state.label

    def set(self, label: str) -> bool:
        req = ChangeState.Request()
        req.transition.label = label
        return self._call(self.change, req).success


def _output(proc) -> str:
    proc.terminate()
    try:
        return proc.communicate(timeout=10)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


@pytest.mark.parametrize("extra, words", [
    ("activate_from: later", ("activate_from", "later", "deactivated | initial | checkpoint")),
    ("autostart: maybe", ("autostart", "maybe")),
    ("y_interface: pose", ("y_interface", "pose", "float64 | joint_state")),
    ("field: torque", ("field", "torque", "position | velocity | effort")),
    ("u_interface: float32", ("u_interface", "float32", "float64 | float64_multi_array")),
    ("u_size: 0", ("u_size", "0", "[1, 1024]")),
    ("u_index: -1", ("u_index", "-1", "[0, 1023]")),
    ("u_fill: .nan", ("u_fill", "nan")),
    ("y_interface: joint_state\n    joint: joint2", ("realtime only", "timing:=realtime")),
    ("timing: realtime\n    y_interface: joint_state", ("needs joint",)),
    ("timing: realtime\n    u_interface: float64_multi_array\n    u_size: 3\n    u_index: 3",
     ("u_index = 3", "u_size = 3", "0 .. 2")),
])
def test_bad_lifecycle_parameters_are_one_line_and_exit_2(tmp_path, extra, words):
    p = run_node_with_params("controller_node", tmp_path, f"controller_node:\n  ros__parameters:\n    {extra}\n",
                             name="bad.yaml")
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "Traceback" not in p.stderr, (p.returncode, p.stderr)
    assert all(w in lines[0] for w in words), lines


def test_autostart_makes_the_node_active_at_once(start, peer):
    proc = start("controller_node", "-p", "timing:=realtime")
    lc = Lifecycle(peer)
    assert lc.state() == "active"
    assert lc.set("deactivate") and lc.state() == "inactive"
    assert lc.set("activate") and lc.state() == "active"
    assert proc.poll() is None


def test_configure_refuses_a_design_strict_design_fails_and_names_the_condition(start, peer):
    proc = start("controller_node", "-p", "autostart:=false", "-p", "strict_design:=true", "-p", "timing:=realtime")
    lc = Lifecycle(peer)
    assert lc.state() == "unconfigured"
    assert not lc.set("configure")
    assert lc.state() == "unconfigured"
    assert lc.set("shutdown")
    assert proc.wait(timeout=30) == 0
    out = proc.stdout.read()
    assert "strict_design: the design fails Gbar = G T strictly positive real (16), (22)" in out, out[-3000:]


def test_the_transitions_as_ros2_defines_them(start, peer):
    proc = start("controller_node", "-p", "autostart:=false", "-p", "timing:=realtime")
    lc = Lifecycle(peer)
    assert lc.state() == "unconfigured"
    assert not lc.set("activate")            # not a transition of unconfigured
    assert lc.set("configure") and lc.state() == "inactive"
    assert lc.set("activate") and lc.state() == "active"
    assert lc.set("deactivate") and lc.state() == "inactive"
    assert lc.set("cleanup") and lc.state() == "unconfigured"
    assert lc.set("configure") and lc.set("activate") and lc.state() == "active"    # made anew
    assert lc.set("shutdown")
    assert proc.wait(timeout=30) == 0, _output(proc)[-3000:]


def test_lockstep_refuses_a_deactivation_naming_realtime(start, peer):
    proc = start("controller_node")
    lc = Lifecycle(peer)
    assert lc.state() == "active"
    assert not lc.set("deactivate") and lc.state() == "active"
    out = _output(proc)
    assert "deactivate refused: in lockstep the plant waits for every u" in out, out[-3000:]
