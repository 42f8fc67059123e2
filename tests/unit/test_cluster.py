"""Studies on a Dask cluster (``--scheduler tcp://HOST:PORT``): the same rows, bit for
bit, as the local process pool; bad addresses exit 2 with one line.

The cluster is a ``distributed.LocalCluster`` of 2 worker processes with every socket on
127.0.0.1 and no dashboard: nothing binds or connects outside the loopback."""
import io
import json
import socket
from contextlib import redirect_stdout

import pytest

from nnac_ros.cli.main import main
from nnac_ros.studies import runner as studies
from nnac_ros.studies.montecarlo import montecarlo
from nnac_ros.studies.runner import check_scheduler, same_rows
from nnac_ros.studies.sweep import sweep

distributed = pytest.importorskip("distributed")

STUDY = ["--scenario", "robust", "--seeds", "4", "--duration", "1.5", "--perturb", "0.2", "--stale", "0.02"]


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c


def _json_of(argv):
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(argv)
    assert code == 0
    return json.loads(out.getvalue())


@pytest.mark.slow
def test_montecarlo_on_a_cluster_equals_the_local_runs(cluster):
    local1 = _json_of(["montecarlo", *STUDY, "--jobs", "1", "--json"])
    local2 = _json_of(["montecarlo", *STUDY, "--jobs", "2", "--json"])
    dist = _json_of(["montecarlo", *STUDY, "--scheduler", cluster.scheduler_address, "--json"])
    assert len(dist["runs"]) == 4 and [r["run"] for r in dist["runs"]] == [0, 1, 2, 3]
    for k, (a, b) in enumerate(zip(local1["runs"], dist["runs"])):
        assert same_rows([a], [b]), f"run {k}: local {a} != cluster {b}"
    assert json.dumps(local1, sort_keys=True) == json.dumps(dist, sort_keys=True)
    assert json.dumps(local2, sort_keys=True) == json.dumps(dist, sort_keys=True)


@pytest.mark.slow
def test_sweep_on_a_cluster_equals_the_local_runs(cluster):
    kw = dict(seeds=2, perturb=0.2, duration=1.0)
    local = sweep("robust", [0.5, 1.5], jobs=1, **kw)
    dist = sweep("robust", [0.5, 1.5], scheduler=cluster.scheduler_address, **kw)
    assert json.dumps(local, sort_keys=True) == json.dumps(dist, sort_keys=True)


@pytest.mark.slow
def test_cluster_runs_are_the_same_whatever_the_order_they_finish(cluster):
    """Rows come back in the order of the runs, not of completion."""
    s = montecarlo("robust", 6, 0.3, duration=0.5, scheduler=cluster.scheduler_address)
    assert [r["run"] for r in s["runs"]] == list(range(6))


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:8786", "tcp://scheduler.example:1", "tcp://[::1]:8786",
                                     "tcp://10.0.0.7:65535"])
def test_scheduler_addresses_accepted(address):
    assert check_scheduler(address) == address


BAD = ["127.0.0.1:8786", "tcp://127.0.0.1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:70000", "http://127.0.0.1:80",
       "tcp://:8786", "tcp://host name:1", "tls://127.0.0.1:8786", ""]


@pytest.mark.parametrize("cmd", ["montecarlo", "sweep"])
@pytest.mark.parametrize("address", BAD)
def test_malformed_scheduler_exits_2_with_one_line(cmd, address, capfd):
    argv = [cmd, "--seeds", "1", "--duration", "0.1", "--scheduler", address]
    if cmd == "sweep":
        argv += ["--amplitudes", "1"]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    out, err = capfd.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "--scheduler" in lines[0] and "tcp://HOST:PORT" in lines[0], err
    assert lines[0].startswith(f"nnac {cmd}: error:") and "Traceback" not in err + out


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("cmd", ["montecarlo", "sweep"])
def test_unreachable_scheduler_exits_2_with_one_line(cmd, capfd, monkeypatch):
    monkeypatch.setattr(studies, "CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{_closed_port()}"
    argv = [cmd, "--seeds", "1", "--duration", "0.1", "--scheduler", address]
    if cmd == "sweep":
        argv += ["--amplitudes", "1"]
    assert main(argv) == 2
    out, err = capfd.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"nnac {cmd}: error: --scheduler {address}") and "answered" in lines[0]
    assert "Traceback" not in err + out
