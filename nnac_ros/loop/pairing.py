"""Who may command the plant: a node pairs with the publisher of its input topic and
tells a foreign one from it through the ROS graph.

DDS on this install has no security plugins (no authentication, no encryption: see
docs/security.md), and rclpy's message info carries no publisher id, so a node cannot
tell samples apart by sender.  What it can see is the graph:
``get_publishers_info_by_topic`` lists every endpoint that publishes on a topic, with
its node name and GID.  :class:`Pairing` holds the endpoints of the paired publisher (the
plant's controller on ``/u``, the controller's plant on ``/y``) and, whenever the matched
publisher count changes, looks again:

* a new endpoint of the paired node's name, once the paired endpoint has left the graph,
  is the same node restarted (a controller that comes back): the pairing moves to it;
* any other new endpoint is **foreign**: the node's ``foreign_*`` policy applies
  (``stop``: end the run before another sample is used; ``warn``: go on, /diagnostics at
  ERROR while it publishes).

What it cannot detect: a publisher that replaces the paired one (same node name, after
the paired one left), or one that forges a node name on an open network.
"""
from __future__ import annotations

import time

#: when the graph and the matched count disagree, look again after this long [s]
RETRY_S = 0.01
#: the node name the graph gives an endpoint before it has heard of its node
UNKNOWN = "_NODE_NAME_UNKNOWN_"


def _gid(info) -> tuple:
    return tuple(info.endpoint_gid)


def _name(info) -> str:
    ns = info.node_namespace.rstrip("/")
    return f"{ns}/{info.node_name}" if ns else info.node_name


class Pairing:
    """The paired publisher(s) of ``sub``'s topic, as the graph shows them."""

    def __init__(self, node, sub):
        self.node = node
        self.sub = sub
        self.topic = sub.topic_name
        self.paired: dict[tuple, str] = {}     # gid -> node name
        self.count = 0
        self.foreign: dict[tuple, str] = {}    # gid -> node name, present now
        self.ever_foreign: list[str] = []
        self.rejoined = 0
        self._retry_at = 0.0

    def _endpoints(self) -> dict[tuple, str]:
        return {_gid(i): _name(i) for i in self.node.get_publishers_info_by_topic(self.topic)}

    def pair(self, names=None) -> str:
        """Pair with the publishers on the topic now: those of the nodes ``names`` (the
        ones that said ready in the start-up handshake), or every one when ``names`` is
        None; any other publisher there is foreign from the start (:meth:`check` reports
        it).  Returns the paired nodes' names as :meth:`names_text` says them."""
        now = self._endpoints()
        if names is None:
            self.paired = now
        else:
            want = set(names)
            self.paired = {g: n for g, n in now.items() if n.rsplit("/", 1)[-1] in want}
        self.count = -1 if len(self.paired) != len(now) else self.sub.get_publisher_count()
        self.foreign = {}
        return self.names_text()

    def names_text(self) -> str:
        """The paired nodes' names for a log line; an endpoint matched before the graph
        heard its node's name is "a node not yet known" (:meth:`learn_names` gets it)."""
        known = sorted({n for n in self.paired.values() if UNKNOWN not in n})
        unknown = sum(UNKNOWN in n for n in self.paired.values())
        if unknown:
            known.append(f"{'a publisher' if unknown == 1 else f'{unknown} publishers'} whose node is not yet "
                         "known in the graph")
        return " and ".join(known) or "none"

    def learn_names(self) -> list[str]:
        """The names of paired endpoints that were not yet known and that the graph knows
        now (each once; cheap when every name is known)."""
        pending = [g for g, n in self.paired.items() if UNKNOWN in n]
        if not pending:
            return []
        now = self._endpoints()
        learned = []
        for g in pending:
            n = now.get(g)
            if n is not None and UNKNOWN not in n:
                self.paired[g] = n
                learned.append(n)
        return sorted(set(learned))

    def learned_line(self) -> str | None:
        """A log line naming the paired nodes the graph has named since the pairing
        (:meth:`learn_names`), or None."""
        learned = self.learn_names()
        if not learned:
            return None
        return f"paired with {' and '.join(learned)} on {self.topic} (its node's name, now known in the graph)"

    @property
    def is_paired(self) -> bool:
        return bool(self.paired)

    def changed(self) -> bool:
        """Cheap: has the number of matched publishers changed since the last look (or did
        the graph not agree with it then, and 10 ms have passed)?"""
        if self.count < 0 or (self.foreign and any(UNKNOWN in n for n in self.foreign.values())):
            return time.monotonic() >= self._retry_at
        return self.sub.get_publisher_count() != self.count

    def check(self) -> dict[tuple, str]:
        """Look at the graph again; returns the foreign endpoints newly seen (gid -> name)."""
        now = self._endpoints()
        self.count = self.sub.get_publisher_count()
        self._retry_at = time.monotonic() + RETRY_S
        if len(now) != self.count:      # the graph lags the match (or the reverse): look again soon
            self.count = -1
        gone = [g for g in self.paired if g not in now]
        new = {g: n for g, n in now.items() if g not in self.paired}
        names = set(self.paired.values())
        if gone and new:
            same = {g: n for g, n in new.items() if n in names}
            if same:            # the paired node restarted: its new endpoint replaces the old
                for g in gone:
                    del self.paired[g]
                self.paired.update(same)
                self.rejoined += 1
                new = {g: n for g, n in new.items() if g not in same}
        fresh = {g: n for g, n in new.items() if g not in self.foreign or UNKNOWN in self.foreign[g]}
        self.foreign = new
        self.ever_foreign.extend(n for n in fresh.values() if n not in self.ever_foreign and UNKNOWN not in n)
        return fresh

    def refresh(self) -> None:
        """The foreign endpoints' names as the graph knows them now (for the reports)."""
        if self.foreign:
            now = self._endpoints()
            self.foreign = {g: now.get(g, n) for g, n in self.foreign.items() if g in now}
            self.ever_foreign.extend(n for n in self.foreign.values() if n not in self.ever_foreign
                                     and UNKNOWN not in n)


def resolve_names(pairing: "Pairing", found: dict[tuple, str], timeout: float = 0.3) -> dict[tuple, str]:
    """``found`` with the node names the graph knows by now: an endpoint is matched before
    the graph hears its node's name (``_NODE_NAME_UNKNOWN_``); wait up to ``timeout`` for it."""
    end = time.monotonic() + timeout
    out = dict(found)
    while any(UNKNOWN in n for n in out.values()):
        now = pairing._endpoints()
        out.update({g: now[g] for g in out if g in now})
        if time.monotonic() >= end:
            break
        time.sleep(0.01)
    return out


def describe(found: dict[tuple, str]) -> str:
    """``'name' (gid 01.0f.2a...)`` of each endpoint, for a log line."""
    return ", ".join(f"{n!r} (gid {'.'.join(f'{b:02x}' for b in g[:8])}...)" for g, n in found.items())
