"""Domain ids the ROS way: the picker of nnac_ros.runtime.env and ROS's domain_coordinator
(launch_testing, ament's isolated test runner) respect each other's reservations."""
import subprocess
import sys

import domain_coordinator

from nnac_ros.runtime import env as rosenv


def test_our_pick_is_reserved_for_domain_coordinator_users():
    a = rosenv.pick_domain_id()
    lo, hi = rosenv.DEFAULT_DOMAIN_RANGE
    b = next(d for d in range(lo, hi) if d != a and not rosenv.domain_in_use(d))   # (the run's own id is in use)
    try:
        # a domain_coordinator user in another process offered our id first gets the next one it is offered
        code = (f"import domain_coordinator\n"
                f"with domain_coordinator.domain_id(selector=iter([{a}, {b}]).__next__) as d: print(d)\n")
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        assert int(p.stdout) == b
    finally:
        rosenv.release_domain_id(a)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert int(p.stdout) == a          # released: free for it again


def test_a_domain_coordinator_reservation_is_in_use_for_our_picker():
    lo, hi = rosenv.DEFAULT_DOMAIN_RANGE
    free = [d for d in range(lo, hi) if not rosenv.domain_in_use(d)]
    assert len(free) >= 2
    with domain_coordinator.domain_id(selector=iter(free).__next__) as d:
        assert rosenv.domain_in_use(d)
        # with only d and one other id in range, the picker never returns d
        other = next(x for x in free if x != d)
        lo2, hi2 = min(d, other), max(d, other) + 1
        for _ in range(5):
            got = rosenv.pick_domain_id(lo2, hi2, lock=False)
            assert got != d
    assert not rosenv.domain_in_use(d)
