"""FastLoop blocks between wake-ups, it does not poll: a loop thread at SCHED_FIFO
(``--priority rt``) that polled would keep the threads it waits on off its core.  With
nothing to take, the loop's thread uses a small share of the wall time, in each of its
ways of waiting: the wait set (the plant and the controller), the batch takes every poll
period (the recorder), and a periodic FastTimer between its ticks."""
import time

import pytest

from helpers import Peer
from nnac_ros.ros.fastloop import FastLoop, FastTimer, LoopHooks

#: how long the loop runs [s], and the largest share of it its thread may spend on the CPU
RUN_S = 1.0
MAX_CPU_SHARE = 0.1


@pytest.mark.parametrize("way", ["wait set", "batch takes", "timer"])
def test_an_idle_fastloop_blocks_instead_of_polling(way):
    from std_msgs.msg import Float64

    from nnac_ros.ros.qos import DATA_QOS
    peer = Peer("nnac_test_fastloop_blocks")
    try:
        node = peer.node
        node.loop = hooks = LoopHooks()
        hooks.hot = True
        ticks = []
        if way in ("wait set", "batch takes"):
            sub = node.create_subscription(Float64, "/nnac_test/fastloop_blocks", lambda m: None, DATA_QOS)
            hooks.add_subscription(sub)
            if way == "batch takes":
                hooks.take_in_batches(0.01)
        else:
            hooks.add_timer(FastTimer(0.01, lambda: ticks.append(time.monotonic())))
        end = time.monotonic() + RUN_S
        cpu0 = time.thread_time()
        FastLoop(node, peer.executor, stop=lambda: time.monotonic() >= end).spin()
        share = (time.thread_time() - cpu0) / RUN_S
        assert share < MAX_CPU_SHARE, f"{way}: the loop's thread was on the CPU {share:.0%} of the time"
        if way == "timer":
            assert len(ticks) >= RUN_S / 0.01 * 0.5, len(ticks)       # it did run its ticks
    finally:
        peer.close()
