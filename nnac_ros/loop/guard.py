"""The foreign-publisher policy of a node's input topic, written once for every node.

A node pairs with the publisher of its input (the plant with its controller on ``/u``, the
controller with its plant on ``/y``) through a :class:`~nnac_ros.loop.pairing.Pairing`.
:class:`ForeignGuard` looks at the graph whenever the pairing says it changed and applies
the node's ``foreign_*`` policy to a publisher that is not the paired one:

* ``stop``: end the run before another sample of it is used (the node's ``stop``
  callable, which raises; the guard first waits, at most ``name_wait_s``, for the graph to
  name the foreign node, so that the reason says who it was);
* ``warn``: go on, with one ERROR line per new foreign publisher.

It also says, once, the name of a paired node the graph had not yet named at the pairing,
and that the paired node came back (a new endpoint of the same node, the old one gone).
It takes plain values and callables (a logger with ``info``, ``warning`` and ``error``),
no rclpy object, so it is tested without DDS.
"""
from __future__ import annotations

from typing import Callable

from .pairing import describe, resolve_names

POLICIES = ("stop", "warn")


class ForeignGuard:
    """The policy ``policy`` (parameter ``param``) for the publishers on ``pairing``'s topic.

    ``peer`` names the paired publisher's role in the lines ("the paired controller");
    ``sample`` the word for one of its samples ("u"); ``stop(detail)`` ends the run (it
    raises), ``detail`` saying what was found and the policy.  ``pair_late``: when nothing
    is paired yet, pair with the publishers there at the next look (``pair_names()`` says
    whose: the nodes that said ready, or None for every one).  ``rejoin_note`` and
    ``warn_note`` end the "came back" and the ``warn`` lines."""

    def __init__(self, pairing, *, peer: str, param: str, policy: str, sample: str, log,
                 stop: Callable[[str], None], name_wait_s: float = 1.0, pair_late: bool = False,
                 pair_names: Callable[[], list | None] = lambda: None, rejoin_note: str = "",
                 warn_note: str = ""):
        if policy not in POLICIES:
            raise ValueError(f"{param} {policy!r}; allowed: {', '.join(POLICIES)}")
        self.pairing = pairing
        self.topic = pairing.topic
        self.peer, self.param, self.policy, self.sample = peer, param, policy, sample
        self.log, self.stop = log, stop
        self.name_wait_s = name_wait_s if policy == "stop" else 0.0
        self.pair_late, self.pair_names = pair_late, pair_names
        self.rejoin_note, self.warn_note = rejoin_note, warn_note

    def due(self) -> bool:
        """Cheap, for every sample: should :meth:`watch` look at the graph before it is used?"""
        p = self.pairing
        return p.changed() or (self.pair_late and not p.is_paired)

    def pair(self) -> None:
        """Pair with the publishers on the topic now (see ``pair_names``) and say with whom."""
        self.log.info(f"paired with {self.pairing.pair(self.pair_names())} on {self.topic}")

    def watch(self) -> None:
        """Look at the publishers on the topic against the pairing and apply the policy to
        the new foreign ones; say a paired node's name once the graph has it."""
        p = self.pairing
        if not p.is_paired and self.pair_late:
            if p.sub.get_publisher_count() >= 1:
                self.pair()
            if not p.is_paired:
                return
        learned = p.learned_line()
        if learned:
            self.log.info(learned)
        if not p.changed():
            return
        rejoined = p.rejoined
        fresh = p.check()
        if p.rejoined != rejoined:
            self.log.warning(f"{self.peer} came back on {self.topic}{self.rejoin_note}")
        if not fresh:
            return
        fresh = resolve_names(p, fresh, self.name_wait_s)
        what = f"a publisher on {self.topic} that is not {self.peer} ({p.names_text()}): {describe(fresh)}"
        if self.policy == "stop":
            self.stop(f"{what} ({self.param} = stop; no {self.sample} of it was used)")
            return
        self.log.error(f"{what}; going on ({self.param} = warn){self.warn_note}")
