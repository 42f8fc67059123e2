"""rclpy's private API, behind one door.

The nodes' lean loop (:mod:`nnac_ros.ros.fastloop`), the parameter checks
(:mod:`nnac_ros.ros.paramdecl`) and the managed controller (``controller_node.lifecycle``)
need four things rclpy does not make public:

* ``_rclpy.WaitSet``: a wait set that holds only the data subscriptions (rclpy's
  executors rebuild one from every entity of the node on each wake-up);
* ``Subscription.handle.take_message``: take one message, with its info, without an
  executor's task machinery;
* ``Node._parameter_overrides``: the parameter values given on the command line and in
  parameter files, to name one that no schema declares;
* ``Service.handle.service_take_request``: take one request of a service, to answer the
  lifecycle services from the realtime loop (:func:`serve_requests`).

They were measured and are tested with the rclpy of the Jazzy series in
:data:`SUPPORTED`; importing this module with another rclpy fails with one line that
says which versions are supported.
"""
from __future__ import annotations

from importlib import metadata

#: the rclpy release series whose private API this module uses (major.minor)
SUPPORTED = ("7.1",)


def _rclpy_version() -> str | None:
    for dist in ("ros-rclpy", "ros-jazzy-rclpy", "rclpy"):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    return None


def check_version(version: str | None) -> None:
    """Raise ``ImportError`` of one line unless ``version`` is of a :data:`SUPPORTED` series."""
    if version is None or ".".join(version.split(".")[:2]) not in SUPPORTED:
        raise ImportError(f"nnac_ros needs rclpy {' or '.join(s + '.x' for s in SUPPORTED)} (the ROS 2 Jazzy "
                          f"series it was measured with: its private WaitSet and take_message), found "
                          f"{version or 'no rclpy'}; install the versions pyproject.toml pins")


check_version(_rclpy_version())


def take_all(sub, with_info: bool) -> int:
    """Take and dispatch every message waiting on ``sub``; returns how many.  With
    ``with_info`` the callback gets the message and its ``MessageInfo`` dict."""
    h, mt, raw, cb = sub.handle, sub.msg_type, sub.raw, sub.callback
    n = 0
    while True:
        taken = h.take_message(mt, raw)
        if taken is None:
            return n
        if with_info:
            cb(taken[0], taken[1])
        else:
            cb(taken[0])
        n += 1


class WaitSet:
    """A wait set of subscriptions only, reused across wake-ups."""

    def __init__(self, context, subscriptions):
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        self._ws = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, context.handle)
        self._by_ptr = {s.handle.pointer: s for s in subscriptions}

    def wait(self, subscriptions, timeout_s: float) -> list:
        """Wait at most ``timeout_s`` for a message on any of ``subscriptions`` (a subset
        of those it was made with); returns the ready ones."""
        ws = self._ws
        ws.clear_entities()
        for s in subscriptions:
            ws.add_subscription(s.handle)
        ws.wait(int(timeout_s * 1e9))
        by_ptr = self._by_ptr
        return [by_ptr[p] for p in ws.get_ready_entities("subscription")]


def parameter_overrides(node) -> dict:
    """The parameter values rclpy took from the command line and parameter files for
    ``node`` (name -> ``Parameter``), before any declaration."""
    return node._parameter_overrides


def serve_requests(service) -> int:
    """Take and answer every request waiting on ``service`` as rclpy's executor does
    (``Service.handle.service_take_request``, the callback, ``send_response``), for a
    service that must answer faster than the loop's slow turn (the managed controller's
    lifecycle services in a realtime run); returns how many."""
    n = 0
    while True:
        with service.handle:
            request, header = service.handle.service_take_request(service.srv_type.Request)
        if header is None:
            return n
        service.send_response(service.callback(request, service.srv_type.Response()), header)
        n += 1
