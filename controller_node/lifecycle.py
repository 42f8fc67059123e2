"""The controller node's lifecycle (a managed node, ROS 2's ``lifecycle_msgs`` services
``/controller_node/change_state``, ``get_state``, ...): the transitions' callbacks, wired
to the ROS-free decisions of :class:`nnac_ros.loop.controller.Activation`.

* configure: the law, the design check (a managed configure waits for it: a design that
  ``strict_design`` refuses fails the transition, naming the condition), the stepper,
  the topics and the timers;
* activate: the law answers from the next y, from the state ``activate_from`` chooses;
* deactivate: no u from now on (the plant's ``u_timeout_action`` applies), the law keeps
  its state; refused in lockstep (the plant waits for every u);
* cleanup: what configure made goes; shutdown: the node ends (exit status 0).

Each activation and deactivation is published on ``/controller/lifecycle``
(``interface.LIFECYCLE_FIELDS``), so the recorder has it and ``--replay`` re-runs the law
across it.  With ``autostart`` (the default) the node configures and activates itself
at start: it behaves as the unmanaged node did, a refusal ending it.
"""
from __future__ import annotations

from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from nnac_ros import interface
from nnac_ros.interface import EXIT_OK, EXIT_PARAMS, UsageError
from nnac_ros.loop.controller import ACTIVATED, DEACTIVATED, Activation
from nnac_ros.ros.rclpy_private import serve_requests
from nnac_ros.ros.runner import StopNode

#: a managed configure waits at most this long for the design check [s]
DESIGN_WAIT_S = 60.0
#: realtime: how often the loop serves the lifecycle services change_state and get_state [s]
LIFECYCLE_SERVE_S = 0.01


class ManagedController(LifecycleNodeMixin):
    """The lifecycle callbacks of :class:`controller_node.node.ControllerNode`, which
    gives ``_configure()`` (what configure makes), ``stepper``, ``design`` and
    ``pub_lifecycle``."""

    def start_lifecycle(self, build) -> None:
        """After the node's own init: the lifecycle services, and with ``autostart``
        configure and activate (a refusal raises its StopNode)."""
        LifecycleNodeMixin.__init__(self)      # its services are served by the loop's slow turn
        if self.params["timing"] == "realtime":     # and every LIFECYCLE_SERVE_S from the loop itself
            self._serve_lifecycle = [s for s in self.services if s.srv_name in
                                     (f"/{self.get_name()}/change_state", f"/{self.get_name()}/get_state")]
            self.fast_timer(LIFECYCLE_SERVE_S, self._serve_lifecycle_requests)
        self.stepper = self.pub_u = self.refused = None
        self.activation = Activation(self.params["timing"], build)
        self._autostarting = self.params["autostart"]      # (a refusal then ends the node: the runner says why)
        if self._autostarting:
            for trigger in (self.trigger_configure, self.trigger_activate):
                if trigger() != TransitionCallbackReturn.SUCCESS:
                    raise self.refused or StopNode(EXIT_PARAMS, "controller_node: autostart failed")
        self._autostarting = False

    def on_configure(self, state):
        """The law, the design check, the stepper, the topics and timers (all made anew)."""
        self._made = (set(self.subscriptions), set(self.publishers), set(self.timers))
        try:
            self._configure()
            if not self.params["autostart"] and not self._design_settled():
                raise StopNode(EXIT_PARAMS, self.design_stop)
        except StopNode as exc:
            self.on_cleanup(state)      # unconfigured again: what it made goes
            return self._refuse(exc.code, exc.reason)
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state):
        try:
            law, text = self.activation.law_for(self.params["activate_from"], self.params["resume_from"])
        except UsageError as exc:
            return self._refuse(EXIT_PARAMS, str(exc))
        if law is not None:
            self.ctrl = law
        self.stepper.activate(law)
        self._lifecycle_event(ACTIVATED, text)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state):
        why = self.activation.deactivate_refusal()
        if why:
            return self._refuse(EXIT_PARAMS, why)
        self.stepper.deactivate()
        self._lifecycle_event(DEACTIVATED, f"deactivated after {self.stepper.steps} steps: no u until activate")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state):
        """Back to unconfigured: what on_configure made goes."""
        self.drop_entities(*self._made)
        self.stepper = self.pub_u = None
        self.activation = Activation(self.params["timing"], self.activation.build)
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state):
        """The node ends (exit status 0) once the transition is answered."""
        self.wall_timer(0.05, self._shut_down)
        return TransitionCallbackReturn.SUCCESS

    def _shut_down(self):
        raise StopNode(EXIT_OK, "controller_node: shut down through its lifecycle")

    def _serve_lifecycle_requests(self) -> None:
        """A transition is answered within LIFECYCLE_SERVE_S of its request, not the loop's
        slow turn (every 0.1 s, one callback at a time, behind the node's timers): a
        deactivation is a span the plant's input policy must bridge."""
        for srv in self._serve_lifecycle:
            serve_requests(srv)

    def _refuse(self, code: int, reason: str):
        self.refused = StopNode(code, reason)
        if not self._autostarting:
            self.get_logger().error(reason)
        return TransitionCallbackReturn.FAILURE

    def _lifecycle_event(self, event: float, text: str) -> None:
        self.get_logger().info(text)
        rec = Float64MultiArray(data=self.activation.record(event, self.stepper.steps, self.params["activate_from"]))
        rec.layout.dim = [MultiArrayDimension(label=interface.record_label(interface.LIFECYCLE_FIELDS), size=3,
                                              stride=3)]
        self.pub_lifecycle.publish(rec)

    def _design_settled(self) -> bool:
        """A managed configure: wait for the design check; False (``design_stop`` says
        why) when strict_design refuses the design."""
        self.design.thread.join(DESIGN_WAIT_S)
        self.design_stop = self.design.poll(self.params["strict_design"], self.get_logger().info)[1]
        return self.design_stop is None
