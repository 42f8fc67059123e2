"""``nnac sweep --param``: a cell is exactly ``nnac sim --set ...`` (bit for bit, for a
factor, an absolute value and a polynomial's bandwidth factor), grids, the ``--amplitudes``
form as one case of it, bad inputs (exit 2, one line), and the same rows on a Dask
cluster.  Short runs only (1-1.5 s of simulated time)."""
from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest

from nnac_ros.cli.main import main
from nnac_ros.core import Scenario
from nnac_ros.studies.sweep import bandwidth, split_values, sweep, sweep_params

DUR = "1.5"


def _json(argv):
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(argv) == 0
    return json.loads(out.getvalue())


def _sim(scenario, sets, seed):
    argv = ["sim", "--scenario", scenario, "--duration", DUR, "--json"]
    for s in list(sets) + [f"controller_node.seed={seed}"]:
        argv += ["--set", s]
    return _json(argv)


def _assert_cell_is_sim(cell, scenario, sets):
    m = _sim(scenario, sets, 0)
    assert cell["set"] == sets
    assert cell["success_rate"] == (0.0 if m["diverged"] else 1.0)
    assert cell["rms_e_last5_median"] == m["rms_e_last5"] and cell["tv_u_median"] == m["tv_u"]
    assert cell["diverged_at_median"] == m["diverged_at"]


def test_factor_cell_equals_nnac_sim_bit_for_bit():
    s = _json(["sweep", "--scenario", "robust-paper", "--param", "controller_node.gamma_w", "--values", "0.5x,2x",
               "--seeds", "1", "--duration", DUR, "--jobs", "1", "--json"])
    assert s["params"] == [{"param": "controller_node.gamma_w", "base": 0.9, "values": ["0.5x", "2x"]}]
    assert [c["values"]["controller_node.gamma_w"] for c in s["cells"]] == [0.9 * 0.5, 0.9 * 2]
    for c in s["cells"]:
        _assert_cell_is_sim(c, "robust-paper", [f"controller_node.gamma_w={c['values']['controller_node.gamma_w']!r}"])
    # the factor matters: the two cells differ
    assert s["cells"][0]["tv_u_median"] != s["cells"][1]["tv_u_median"]


def test_absolute_value_cell_equals_nnac_sim_bit_for_bit():
    s = _json(["sweep", "--scenario", "robust", "--param", "all.td", "--values", "0.005", "--seeds", "1",
               "--duration", DUR, "--jobs", "1", "--json"])
    (c,) = s["cells"]
    assert c["values"] == {"all.td": 0.005} and c["labels"] == {"all.td": "0.005"}
    _assert_cell_is_sim(c, "robust", ["all.td=0.005"])
    assert Scenario.load("robust", c["set"]).params()["controller_node"]["td"] == 0.005


def test_polynomial_factors_bandwidth_and_gain():
    nad, dad = [50.0, 300.0, 300.0], [1.0, 30.0, 200.0]
    for f in (0.5, 2.0, 4.0):
        n2, d2 = bandwidth(nad, f), bandwidth(dad, f)
        # roots times F, p(0) kept: G_ad(s/F)
        assert np.allclose(np.sort_complex(np.roots(d2)), np.sort_complex(f * np.roots(dad)))
        assert np.allclose(np.sort_complex(np.roots(n2)), np.sort_complex(f * np.roots(nad)))
        assert n2[-1] == nad[-1] and d2[-1] == dad[-1]
        s = 1j * 3.7
        assert np.isclose(np.polyval(n2, s) / np.polyval(d2, s), np.polyval(nad, s / f) / np.polyval(dad, s / f))
    s = sweep_params("robust", [("controller_node.nad_num+nad_den", "2x"), ("controller_node.t_num", "3g")],
                     seeds=1, duration=1.0, jobs=1)
    (c,) = s["cells"]
    assert c["values"]["controller_node.nad_num+nad_den"] == [[12.5, 150.0, 300.0], [0.25, 15.0, 200.0]]
    assert c["values"]["controller_node.t_num"] == [1.5, 3.0]
    assert c["set"] == ["controller_node.nad_num=[12.5, 150.0, 300.0]", "controller_node.nad_den=[0.25, 15.0, 200.0]",
                        "controller_node.t_num=[1.5, 3.0]"]
    from nnac_ros.core import simulate
    m = simulate(Scenario.load("robust", c["set"] + ["controller_node.seed=0"]), 1.0).metrics
    assert c["tv_u_median"] == m["tv_u"] and c["rms_e_last5_median"] == m["rms_e_last5"]


def test_grid_of_two_parameters():
    s = sweep_params("robust", [("controller_node.gamma_phi", "0.5x,2x"),
                                ("controller_node.robust_fn", "sat,tanh,frac")],
                     seeds=2, duration=1.0, jobs=2)
    assert len(s["cells"]) == 6
    assert [(c["labels"]["controller_node.gamma_phi"], c["labels"]["controller_node.robust_fn"]) for c in s["cells"]] \
        == [(g, f) for g in ("0.5x", "2x") for f in ("sat", "tanh", "frac")]
    one = sweep_params("robust", [("controller_node.robust_fn", "frac")], seeds=2, duration=1.0, jobs=1,
                       overrides=["controller_node.gamma_phi=0.2"])
    assert {k: v for k, v in s["cells"][5].items() if k not in ("values", "labels", "set")} == \
        {k: v for k, v in one["cells"][0].items() if k not in ("values", "labels", "set")}
    assert len({c["tv_u_median"] for c in s["cells"]}) == 6


def test_amplitudes_form_is_one_case_of_param():
    old = _json(["sweep", "--scenario", "robust", "--amplitudes", "0.5,2", "--seeds", "2", "--duration", DUR,
                 "--jobs", "1", "--json"])
    assert set(old) == {"scenario", "label", "overrides", "seeds", "perturb", "duration", "timing", "amplitudes"}
    new = _json(["sweep", "--scenario", "robust", "--param", "reference_node.amplitude", "--values", "0.5,2",
                 "--seeds", "2", "--duration", DUR, "--jobs", "1", "--json"])
    assert [a["amplitude"] for a in old["amplitudes"]] == [0.5, 2.0]
    for a, c in zip(old["amplitudes"], new["cells"]):
        assert c["set"] == [f"reference_node.amplitude={a['amplitude']!r}"]
        assert {k: v for k, v in a.items() if k != "amplitude"} == \
            {k: v for k, v in c.items() if k not in ("values", "labels", "set")}
    assert old["amplitudes"][0]["success_rate"] == 1.0 and old["amplitudes"][1]["success_rate"] == 0.0
    assert sweep("robust", "0.5,2", seeds=2, duration=float(DUR), jobs=2) == old


def test_split_values_keeps_vectors():
    assert split_values("0.5x, [1, 2, 3],4") == ["0.5x", "[1, 2, 3]", "4"]


def test_text_output_and_plot(tmp_path, capsys):
    png = tmp_path / "s.png"
    assert main(["sweep", "--param", "controller_node.epsilon", "--values", "0.5x,2", "--param", "all.c",
                 "--values", "1x,2x", "--seeds", "1", "--duration", "0.5", "--jobs", "1", "--plot", str(png)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == 2 + 4 and "0.5x = 0.45" in out[2] and "2x = 4" in out[3]
    assert png.stat().st_size > 0


def test_help_documents_the_factors(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    h = capsys.readouterr().out
    assert "bandwidth" in h and "p(s/F)" in h and "Fg" in h and "--param" in h


BAD = [
    (["--param", "controller_node.gama", "--values", "1"], "gama"),                      # unknown name
    (["--param", "nosuch_node.gamma_w", "--values", "1"], "nosuch_node"),                # unknown node
    (["--param", "gamma_w", "--values", "1"], "NODE.NAME"),
    (["--param", "controller_node.gamma_w", "--values", "-1"], "[0.0, 1000000.0]"),     # outside the schema range
    (["--param", "controller_node.gamma_w", "--values", "2e7"], "[0.0, 1000000.0]"),
    (["--param", "controller_node.gamma_w", "--values", "2e7x"], "[0.0, 1000000.0]"),   # a factor beyond the range
    (["--param", "controller_node.hidden", "--values", "0"], "[1, 1000]"),
    (["--param", "controller_node.n1", "--values", "2"], "relative_degree + 1"),         # a rule of the schema
    (["--param", "controller_node.gamma_w", "--values", "0x"], "factor"),               # malformed factors
    (["--param", "controller_node.gamma_w", "--values", "2..x"], "factor"),
    (["--param", "controller_node.gamma_w", "--values", "infx"], "factor"),
    (["--param", "controller_node.gamma_w", "--values", "1,,2"], "--values"),
    (["--param", "controller_node.hidden", "--values", "2x"], "integer"),
    (["--param", "controller_node.hidden", "--values", "2.5"], "integer"),
    (["--param", "controller_node.robust_fn", "--values", "2x"], "sgn | sat | tanh | frac"),
    (["--param", "controller_node.gamma_w", "--values", "2g"], "polynomials"),
    (["--param", "controller_node.t_num", "--values=-2g"], "factor"),
    (["--param", "controller_node.t_num", "--values", "[1, 2"], "t_num"),
    (["--param", "controller_node.seed", "--values", "1,2"], "run index"),              # owned by the seeding
    (["--param", "plant_node.duration", "--values", "1"], "--duration"),
    (["--param", "controller_node.y_timeout", "--values", "1"], "node-only"),          # not read offline
    (["--param", "controller_node.td", "--values", "0.001"], "all.td"),
    (["--param", "controller_node.gamma_w+gamma_v", "--values", "2x"], "polynomials"),
    (["--param", "controller_node.nad_num+nad_den", "--values", "[1, 2]"], "factors"),
    (["--param", "controller_node.gamma_w"], "--values"),
    (["--param", "controller_node.gamma_w", "--values", "1", "--amplitudes", "1"], "--amplitudes"),
    ([], "--param"),
]


@pytest.mark.parametrize("argv,word", BAD)
def test_bad_param_inputs_exit_2_with_one_line(argv, word, capfd):
    try:
        code = main(["sweep", "--seeds", "1", "--duration", "0.1", "--jobs", "1", *argv])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    out, err = capfd.readouterr()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("nnac sweep: error:") and word in lines[0], lines[0]
    assert "Traceback" not in err + out and out == ""


@pytest.mark.slow
def test_param_sweep_and_study_on_a_cluster_equal_the_local_runs():
    distributed = pytest.importorskip("distributed")
    from nnac_ros.report.sensitivity import CONSTANTS, study
    axes = [("controller_node.gamma_w", "0.5x,2x"), ("controller_node.nad_num+nad_den", "2x")]
    local = sweep_params("robust", axes, seeds=2, duration=1.0, jobs=1)
    consts = [c for c in CONSTANTS if c.key in ("gamma_phi", "n1")]
    st_local = study(seeds=2, jobs=2, duration=1.0, constants=consts, conditions=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cl:
        dist = sweep_params("robust", axes, seeds=2, duration=1.0, scheduler=cl.scheduler_address)
        st_dist = study(seeds=2, duration=1.0, constants=consts, conditions=False, scheduler=cl.scheduler_address)
    assert json.dumps(local, sort_keys=True) == json.dumps(dist, sort_keys=True)
    assert json.dumps(st_local, sort_keys=True) == json.dumps(st_dist, sort_keys=True)


# ---------------------------------------------------------------------------------------
# the report's sensitivity study (nnac_ros.report.sensitivity): its cells are sweep cells

@pytest.mark.slow
def test_sensitivity_study_cells_are_sweep_cells_and_the_section_renders(tmp_path):
    from nnac_ros.report import sensitivity as R
    consts = [c for c in R.CONSTANTS if c.key in ("gamma_phi", "c", "g_ad", "t", "td")]
    data = R.study(seeds=2, jobs=2, duration=1.0, constants=consts)
    assert data["runs"] == 2 * 2 * sum(len(split_values(c.values)) for c in consts)
    for scen, _ in R.LAWS:
        for c in consts:
            one = sweep_params(scen, [(c.param, c.values)], seeds=2, duration=1.0, jobs=1)
            got = data["sweeps"][scen][c.key]
            kept = [{k: v for k, v in x.items() if k not in ("factor", "design", "condition12")} for x in got["cells"]]
            assert kept == one["cells"], (scen, c.key)
            assert [x["factor"] for x in got["cells"]] == (
                [0.1, 0.25, 0.5, 1.0, 2.0, 4.0, 10.0] if c.key != "td" else [0.5, 1.0, 2.5, 5.0, 10.0])
    d = data["sweeps"]["robust"]["g_ad"]["cells"][3]["design"]
    assert d["spr"] is False and d["gbar0"] == 0.0 and d["min_re_gbar"] < 0      # the paper's design is not SPR
    assert 0 < data["sweeps"]["robust"]["c"]["cells"][3]["condition12"]["holds_pct"] <= 100
    text = R.section(data)
    assert text.startswith(R.BEGIN) and text.rstrip().endswith(R.END)
    rows = [ln for ln in text.splitlines() if ln.startswith("| ") and "%" in ln and "," in ln]
    assert len(rows) == sum(len(split_values(c.values)) for c in consts)
    for h in ("The Conclusions", "The Abstract", "Which sample time"):
        assert h in text
    rep = tmp_path / "REPORT.md"
    rep.write_text("# R\n\n## Observations beyond the paper\n\nx\n")
    R.insert_section(rep, text)
    R.insert_section(rep, text.replace("Which sample time", "WHICH SAMPLE TIME"))      # replaced, not added
    doc = rep.read_text()
    assert doc.count(R.BEGIN) == 1 and "WHICH SAMPLE TIME" in doc and doc.index(R.END) < doc.index("## Observations")
    R.plot(data, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 0


def test_sensitivity_verdict_ranges():
    from nnac_ros.report import sensitivity as R

    def cell(f, ok, rms):
        return {"factor": f, "success_rate": ok, "rms_e_last5_median": rms, "diverged_runs": []}
    cells = [cell(0.1, 0.0, None), cell(0.5, 0.95, 0.011), cell(1.0, 1.0, 0.01), cell(2.0, 1.0, 0.03),
             cell(4.0, 0.5, 0.01)]
    assert R._contiguous(cells, R._loses) == (0.5, 2.0)          # one seed of 20 lost is within the tolerance
    assert R._contiguous(cells, lambda c, b: R._loses(c, b) or R._rms_moves(c, b)) == (0.5, 1.0)
    assert R._wide(cells, 0.5, 2.0) and not R._wide(cells, 0.5, 1.0)


def test_every_reversing_cell_of_both_laws_is_confirmed_once():
    from nnac_ros.report import sensitivity as R

    def cell(f, ok, lost=()):
        return {"factor": f, "success_rate": ok, "diverged_runs": list(lost), "set": [f"all.c={2 * f}"],
                "labels": {"all.c": f"{f:g}x"}}

    def sweep(*cells):
        return {"params": [{"param": "all.c"}], "cells": list(cells)}
    data = {"sweeps": {
        "robust": {"c": sweep(cell(0.5, 0.5, (3, 4)), cell(1.0, 1.0), cell(2.0, 0.9, (7, 8))),
                   "t": sweep(cell(0.25, 0.0, range(20)), cell(1.0, 1.0), cell(4.0, 0.0, range(20)))},
        "robust-paper": {"c": sweep(cell(0.5, 0.95, (2,)), cell(1.0, 1.0), cell(2.0, 0.05, range(1, 20)))}}}
    got = [(s["scenario"], s["constant"], s["label"], s["seed"]) for s in R.surprising(data)]
    # one per law and constant, the biggest loss within [1/2, 2] first; t loses only beyond a factor of 2,
    # the printed law's 0.5x loses one seed (within the tolerance)
    assert got == [("robust-paper", "c", "2x", 1), ("robust", "c", "0.5x", 3)]
