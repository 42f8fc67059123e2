"""A client of the standard lifecycle services of a managed node (``lifecycle_msgs``:
``/<node>/change_state``, ``/<node>/get_state``), as ``ros2 lifecycle set|get`` calls them,
for ``nnac launch`` and the tests (no ``ros2`` CLI needed).

``python -m nnac_ros.ros.lifecycle NODE TRANSITION`` (configure, activate, deactivate,
cleanup, shutdown) asks for a transition and exits 0 when it succeeded, 1 when the node
refused it, 2 for a bad argument; ``python -m nnac_ros.ros.lifecycle NODE get`` prints the
node's state.  It runs in its own process with the caller's environment (the launcher's
``ROS_DOMAIN_ID``, discovery kept on this host by :mod:`nnac_ros.runtime.env`)."""
from __future__ import annotations

import sys

from nnac_ros.interface import UsageError

#: the transitions by label (lifecycle_msgs/msg/Transition)
TRANSITIONS = ("configure", "activate", "deactivate", "cleanup", "shutdown")
#: how long a call waits for the service and its answer [s]
CALL_TIMEOUT_S = 10.0


def _call(client_node, srv_type, name: str, request, timeout_s: float):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    client = client_node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=timeout_s):
        raise TimeoutError(f"no service {name} within {timeout_s:g} s")
    future = client.call_async(request)
    executor = SingleThreadedExecutor(context=client_node.context)
    executor.add_node(client_node)
    rclpy.spin_until_future_complete(client_node, future, executor=executor, timeout_sec=timeout_s)
    executor.shutdown(timeout_sec=0.5)
    if not future.done():
        raise TimeoutError(f"{name}: no answer within {timeout_s:g} s")
    return future.result()


def lifecycle_call(node: str, what: str, timeout_s: float = CALL_TIMEOUT_S):
    """``what``: a transition label (returns True when it succeeded) or ``get`` (returns
    the state's label).  Raises UsageError for a label that is neither, TimeoutError when
    the node does not answer."""
    if what not in TRANSITIONS + ("get",):
        raise UsageError(f"lifecycle: {what!r}: allowed: {' | '.join(TRANSITIONS)} | get")
    import rclpy
    from lifecycle_msgs.srv import ChangeState, GetState

    from nnac_ros.runtime.env import ensure_local_discovery
    ensure_local_discovery()
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        client_node = rclpy.create_node("nnac_lifecycle_client", context=context)
        node = node.lstrip("/")
        if what == "get":
            return _call(client_node, GetState, f"/{node}/get_state", GetState.Request(), timeout_s).current_state.label
        req = ChangeState.Request()
        req.transition.label = what
        return bool(_call(client_node, ChangeState, f"/{node}/change_state", req, timeout_s).success)
    finally:
        rclpy.try_shutdown(context=context)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print("usage: python -m nnac_ros.ros.lifecycle NODE TRANSITION|get", file=sys.stderr)
        return 2
    try:
        out = lifecycle_call(argv[0], argv[1])
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except TimeoutError as exc:
        print(f"lifecycle: {exc}", file=sys.stderr)
        return 1
    if argv[1] == "get":
        print(out)
        return 0
    print(f"{argv[0]}: {argv[1]} {'succeeded' if out else 'refused'}")
    return 0 if out else 1


if __name__ == "__main__":
    sys.exit(main())
