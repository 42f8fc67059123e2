"""``nnac play``: republish a bag into a live ROS graph with its recorded timing.

Messages go out as the recorded serialized (CDR) bytes (rclpy's ``Publisher.publish``
accepts ``bytes`` and calls ``publish_raw``: nothing is deserialised), in log-time
order, message ``i`` at ``start + (log_time_i - log_time_0) / rate``.  ``/clock`` is
published too: the bag's own ``/clock`` messages if it holds any, else (a realtime
recording, whose ``/clock`` topic is empty, or a bag without the topic) one Clock per
distinct log time, sent just before that time's messages (``--no-clock`` to skip).
QoS of every publisher: the network's (:data:`nnac_ros.interface.DATA_QOS`).  With
``--wait-subscribers N`` playback starts only once the publishers have at least N
matched subscriptions in total.  The process runs with localhost-only discovery and a
domain id of its own (``--domain-id``, else ``$ROS_DOMAIN_ID``, else a free one is
picked and printed).  rclpy is imported only when playing.

``python -m nnac_ros.ros.play BAG [--rate R] [--topics T ...] [--loop]`` or ``nnac play``.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from nnac_ros import interface
from nnac_ros.interface import UsageError
from nnac_ros.runtime import args as cliargs

ACK_TIMEOUT_S = 5.0


@dataclass
class Playlist:
    """The messages to play, in order.

    Attributes
    ----------
    topics : dict of topic -> type name
    log_time_ns : ndarray of int64
    topic_index : ndarray of int
        Index into ``names`` for each message.
    names : list of str
    payloads : list of bytes
    """

    topics: dict
    log_time_ns: np.ndarray
    topic_index: np.ndarray
    names: list
    payloads: list

    def __len__(self) -> int:
        return len(self.payloads)


def load_playlist(bag: str | os.PathLike, topics=None, clock: bool = True) -> Playlist:
    """Read the messages of ``bag`` (all topics, or ``topics`` plus ``/clock``) in log-time order.

    Raises
    ------
    BagError
        If the bag is unreadable or not whole, or a requested topic is not in it.
    """
    from nnac_ros.bag import BagError, bag_info, encode_clock, read_serialized

    stats = bag_info(bag).topics
    types = {topic: st.type for topic, st in stats.items()}
    if topics:
        unknown = sorted(set(topics) - set(types))
        if unknown:
            raise BagError(f"{bag}: topics not in the bag: {unknown}; it has {sorted(types)}")
    wanted = set(topics or types)
    # a realtime recording lists /clock with no message in it (nothing published one):
    # such a bag has no clock of its own and gets one made from its log times
    own_clock = stats[interface.CLOCK_TOPIC].count > 0 if interface.CLOCK_TOPIC in stats else False
    if clock and own_clock:
        wanted.add(interface.CLOCK_TOPIC)
    if not clock or not own_clock:
        wanted.discard(interface.CLOCK_TOPIC)
    msgs = read_serialized(bag, wanted)
    names, t, ix, payloads = list(msgs.names), msgs.log_time_ns, msgs.topic_index, msgs.payloads
    if clock and not own_clock and len(t):
        names.append(interface.CLOCK_TOPIC)
        uniq = np.unique(t)
        t = np.concatenate([uniq, t])               # stable sort below puts each clock first
        ix = np.concatenate([np.full(len(uniq), len(names) - 1), ix])
        payloads = [encode_clock(int(v)) for v in uniq] + payloads
        types[interface.CLOCK_TOPIC] = interface.CLOCK
    order = np.argsort(t, kind="stable")
    return Playlist({n: types[n] for n in names}, t[order], ix[order], names,
                    [payloads[i] for i in order.tolist()])


def message_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name``."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"message type {type_name!r} is not available to rclpy here") from None


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--rate", type=cliargs.positive, default=1.0, help="playback speed factor > 0 (default 1)")
    p.add_argument("--topics", nargs="+", default=None, metavar="T", help="play only these topics (and /clock)")
    p.add_argument("--loop", action="store_true", help="play again from the start until interrupted")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--wait-subscribers", type=cliargs.non_negative_int, default=0, metavar="N",
                   help="start once the publishers have N matched subscriptions in total (default 0: at once)")
    p.add_argument("--wait-timeout", type=cliargs.positive, default=60.0, metavar="S",
                   help="give up (exit 1) if the subscribers are not there after S seconds (default 60)")
    p.add_argument("--domain-id", type=cliargs.domain_id, default=None,
                   help="ROS_DOMAIN_ID (default: $ROS_DOMAIN_ID, else a free one is picked)")


def _setup_env(domain_id: int | None) -> str:
    from nnac_ros.runtime.env import DISCOVERY_RANGE_VAR, DOMAIN_ID_VAR, LOCALHOST, ensure_local_discovery
    if domain_id is not None:
        os.environ[DOMAIN_ID_VAR] = str(int(domain_id))
    env = ensure_local_discovery(pick=True)
    if env[DISCOVERY_RANGE_VAR] != LOCALHOST:
        raise UsageError(f"nnac play runs only with {DISCOVERY_RANGE_VAR}={LOCALHOST}, "
                         f"not {env[DISCOVERY_RANGE_VAR]!r}")
    return env[DOMAIN_ID_VAR]


def play(pl: Playlist, rate: float = 1.0, loop: bool = False, wait_subscribers: int = 0,
         wait_timeout: float = 60.0, log=print) -> dict:
    """Publish a :class:`Playlist` (in a private rclpy context; the environment must be set).

    Returns
    -------
    dict
        ``published`` (messages), ``passes``, ``wall_s`` (playback time), ``late_max_ms``
        (worst lag behind schedule), ``matched`` (subscriptions at the start).

    Raises
    ------
    TimeoutError
        If ``wait_subscribers`` are not matched within ``wait_timeout`` seconds.
    """
    import rclpy
    from rclpy.context import Context
    from rclpy.duration import Duration
    from rclpy.signals import SignalHandlerOptions

    from nnac_ros.ros.qos import DATA_QOS as qos

    if not rate > 0:
        raise UsageError(f"--rate must be > 0, got {rate}")
    from nnac_ros.runtime.netwait import wait_for_network
    wait_for_network()          # Fast DDS takes the host's interfaces once, at rclpy.init
    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C: KeyboardInterrupt
    node = None
    try:
        node = rclpy.create_node("nnac_play", context=ctx, start_parameter_services=False,
                                 enable_rosout=False)
        pubs = [node.create_publisher(message_class(pl.topics[n]), n, qos) for n in pl.names]
        deadline = time.monotonic() + wait_timeout
        matched = sum(p.get_subscription_count() for p in pubs)
        if wait_subscribers > 0:
            log(f"waiting for {wait_subscribers} subscription(s)...")
        while matched < wait_subscribers:
            if time.monotonic() > deadline:
                raise TimeoutError(f"only {matched} of {wait_subscribers} subscriptions matched "
                                   f"after {wait_timeout:g} s")
            time.sleep(0.01)
            matched = sum(p.get_subscription_count() for p in pubs)
        publish = [p.publish for p in pubs]
        rel = (pl.log_time_ns - (pl.log_time_ns[0] if len(pl) else 0)) * (1e-9 / rate)
        rel_l, idx_l, pay = rel.tolist(), pl.topic_index.tolist(), pl.payloads
        pc, sleep = time.perf_counter, time.sleep
        sent = passes = 0
        late = 0.0
        t_start = pc()
        while True:
            start = pc()
            for due, j, data in zip(rel_l, idx_l, pay):
                wait = start + due - pc()
                if wait > 0:
                    sleep(wait)
                else:
                    late = max(late, -wait)
                publish[j](data)
            sent += len(pay)
            passes += 1
            if not loop or not len(pl):
                break
        wall = pc() - t_start
        acked_by = time.monotonic() + ACK_TIMEOUT_S       # let reliable delivery finish
        for p in pubs:
            p.wait_for_all_acked(Duration(seconds=max(0.0, acked_by - time.monotonic())))
        return {"published": sent, "passes": passes, "wall_s": wall, "late_max_ms": late * 1e3,
                "matched": matched}
    finally:
        if node is not None:
            node.destroy_node()
        ctx.try_shutdown()


def play_main(args) -> int:
    """Run ``nnac play`` from parsed arguments; exit status 0, 1 (no subscribers), 2 (bad bag / args)."""
    import signal


    def _term(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, _term)
    try:
        pl = load_playlist(args.bag, args.topics, clock=not args.no_clock)
        domain = _setup_env(args.domain_id)
    except (UsageError, OSError) as exc:     # (BagError is one)
        print(f"nnac play: error: {cliargs.error_line(exc)}", file=sys.stderr)
        return 2
    span = (pl.log_time_ns[-1] - pl.log_time_ns[0]) * 1e-9 if len(pl) else 0.0
    print(f"playing {len(pl)} messages on {len(pl.names)} topics, {span:.3f} s of log time at rate "
          f"{args.rate:g}, ROS_DOMAIN_ID={domain}", flush=True)
    try:
        st = play(pl, args.rate, args.loop, args.wait_subscribers, args.wait_timeout,
                  log=lambda s: print(s, flush=True))
    except TimeoutError as exc:
        print(f"nnac play: {exc}", file=sys.stderr)
        return 1
    except UsageError as exc:
        print(f"nnac play: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(f"SUMMARY published={st['published']} passes={st['passes']} wall={st['wall_s']:.3f} "
          f"late_max_ms={st['late_max_ms']:.3f} matched={st['matched']}", flush=True)
    return 0


def main(argv=None) -> int:
    ap = cliargs.Parser(prog="python -m nnac_ros.ros.play", description=__doc__.splitlines()[0])
    add_arguments(ap)
    return play_main(ap.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
