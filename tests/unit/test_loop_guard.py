"""The foreign-publisher policy (nnac_ros.loop.guard) on a graph held in memory: a real
:class:`~nnac_ros.loop.pairing.Pairing` over a fake node and subscription, no DDS."""
from types import SimpleNamespace

import pytest

from nnac_ros.loop.guard import ForeignGuard
from nnac_ros.loop.pairing import UNKNOWN, Pairing


class Graph:
    """The publishers on one topic, as ``get_publishers_info_by_topic`` lists them; a
    name in ``names_later`` is given as unknown for the first ``unknown_looks`` looks."""

    def __init__(self, topic="/u"):
        self.topic = topic
        self.endpoints = []          # [gid bytes, node name]
        self.looks = 0
        self.names_later: dict[bytes, int] = {}

    def add(self, name: str, gid: int, unknown_looks: int = 0) -> None:
        g = bytes([gid] * 16)
        self.endpoints.append([g, name])
        if unknown_looks:
            self.names_later[g] = self.looks + unknown_looks

    def remove(self, gid: int) -> None:
        self.endpoints = [e for e in self.endpoints if e[0] != bytes([gid] * 16)]

    def get_publishers_info_by_topic(self, topic):
        assert topic == self.topic
        self.looks += 1
        return [SimpleNamespace(endpoint_gid=g, node_namespace="/",
                                node_name=UNKNOWN if self.names_later.get(g, 0) > self.looks else n)
                for g, n in self.endpoints]

    # the subscription's side
    @property
    def topic_name(self):
        return self.topic

    def get_publisher_count(self) -> int:
        return len(self.endpoints)


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text, **kw):
        self.lines.append(("info", text))

    def warning(self, text, **kw):
        self.lines.append(("warning", text))

    def error(self, text, **kw):
        self.lines.append(("error", text))


class Stopped(Exception):
    pass


def _stop(detail):
    raise Stopped(detail)


def plant_guard(graph, policy="stop", names=None):
    """The plant's guard of /u, as plant_node makes it."""
    log = Log()
    g = ForeignGuard(Pairing(graph, graph), peer="the paired controller", param="foreign_u", policy=policy,
                     sample="u", log=log, stop=_stop, pair_late=True, pair_names=lambda: names,
                     rejoin_note=" (a new endpoint of the same node, the old one gone)",
                     warn_note=": its u cannot be told from the controller's")
    return g, log


def test_the_plant_pairs_with_the_first_publisher_then_is_quiet():
    graph = Graph()
    g, log = plant_guard(graph)
    assert g.due()                   # nothing paired: look
    g.watch()
    assert not g.pairing.is_paired and log.lines == []
    graph.add("controller_node", 1)
    assert g.due()
    g.watch()
    assert g.pairing.is_paired
    assert log.lines == [("info", "paired with controller_node on /u")]
    assert not g.due()               # the count did not change since


def test_a_foreign_publisher_stops_the_run_naming_it():
    graph = Graph()
    graph.add("controller_node", 1)
    g, log = plant_guard(graph, names=["controller_node"])
    g.pair()
    graph.add("intruder", 2)
    assert g.due()
    with pytest.raises(Stopped) as e:
        g.watch()
    detail = str(e.value)
    assert detail.startswith("a publisher on /u that is not the paired controller (controller_node): 'intruder' "
                             "(gid 02.02.02.02.02.02.02.02...)"), detail
    assert detail.endswith("(foreign_u = stop; no u of it was used)"), detail
    assert g.pairing.ever_foreign == ["intruder"]


def test_pairing_with_the_ready_controller_leaves_the_others_foreign():
    graph = Graph()
    graph.add("controller_node", 1)
    graph.add("intruder", 2)
    g, log = plant_guard(graph, names=["controller_node"])
    g.pair()
    assert log.lines == [("info", "paired with controller_node on /u")]
    with pytest.raises(Stopped, match="'intruder'"):
        g.watch()


def test_stop_waits_for_the_graph_to_name_the_foreign_node():
    graph = Graph()
    graph.add("controller_node", 1)
    g, _ = plant_guard(graph)
    g.pair()
    graph.add("late_named", 3, unknown_looks=3)
    with pytest.raises(Stopped) as e:
        g.watch()
    assert "'/late_named'" in str(e.value) or "'late_named'" in str(e.value), str(e.value)
    assert UNKNOWN not in str(e.value)


def test_warn_says_it_once_and_goes_on():
    graph = Graph()
    graph.add("controller_node", 1)
    g, log = plant_guard(graph, policy="warn")
    g.pair()
    graph.add("intruder", 2)
    g.watch()
    g.watch()
    errors = [t for lv, t in log.lines if lv == "error"]
    assert len(errors) == 1, log.lines
    assert errors[0].endswith("; going on (foreign_u = warn): its u cannot be told from the controller's")
    assert g.pairing.foreign and not g.due()


def test_the_paired_node_that_comes_back_is_not_foreign():
    graph = Graph()
    graph.add("controller_node", 1)
    g, log = plant_guard(graph)
    g.pair()
    graph.remove(1)
    g.watch()                        # it left
    graph.add("controller_node", 4)
    g.watch()                        # a new endpoint of the same node: no Stopped
    assert ("warning", "the paired controller came back on /u (a new endpoint of the same node, the old one "
                       "gone)") in log.lines
    assert not g.pairing.foreign


def test_a_name_the_graph_learns_later_is_said_once():
    graph = Graph()
    graph.add("controller_node", 1, unknown_looks=2)
    g, log = plant_guard(graph)
    g.pair()
    assert log.lines == [("info", "paired with a publisher whose node is not yet known in the graph on /u")]
    g.watch()
    g.watch()
    learned = [t for _, t in log.lines if "now known" in t]
    assert learned == ["paired with controller_node on /u (its node's name, now known in the graph)"]


def test_the_controllers_form_of_the_policy():
    """The controller's guard of /y: it pairs elsewhere (no pairing at a look), its lines
    name the plant and y."""
    graph = Graph("/y")
    log = Log()
    g = ForeignGuard(Pairing(graph, graph), peer="the paired plant", param="foreign_y", policy="stop", sample="y",
                     log=log, stop=_stop, name_wait_s=0.3)
    g.watch()
    assert not g.pairing.is_paired and log.lines == []
    graph.add("plant_node", 1)
    g.pairing.pair()
    graph.remove(1)
    g.watch()
    graph.add("plant_node", 5)
    g.watch()
    assert log.lines == [("warning", "the paired plant came back on /y")]
    graph.add("other", 6)
    with pytest.raises(Stopped) as e:
        g.watch()
    assert str(e.value).startswith("a publisher on /y that is not the paired plant (plant_node): 'other'")
    assert str(e.value).endswith("(foreign_y = stop; no y of it was used)")


def test_an_unknown_policy_is_refused():
    graph = Graph()
    with pytest.raises(ValueError, match="foreign_u 'ignore'"):
        plant_guard(graph, policy="ignore")
