"""Design synthesis (``nnac design --synthesize``, nnac_ros/core/synth.py): the designs
for r = 1, 2, 3 pass every condition of ``nnac design --strict`` (the check itself, and the
grid-free SPR certificate), the linear loop is the closed form asked for, the paper's own
design still fails, impossible requests end with exit status 2 and one line, and the
scenario file written round-trips through ``nnac design --strict`` and tracks in
``nnac sim`` (and, slow, through the node network bit for bit as ``nnac sim``)."""
import json
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_lockstep_network_is_sim, run_cli
from nnac_ros.core import Scenario, resolve_scenario, simulate
from nnac_ros.core.design import check_design, spr_certificate
from nnac_ros.core.plugins import on_python_path
from nnac_ros.core.synth import scenario_text, synthesize

ROOT = Path(__file__).resolve().parents[2]
#: the relative-degree-3 plant of the example plug-in package (read from its source tree)
EXAMPLE_SRC = ROOT / "examples" / "nnac_example_plants"
R3_PLANT = "nnac_example_plants.plants:LaggedAeroPendulum"
#: the example's r = 3 tuning of the robust term (its scenario aeropendulum-lag-robust):
#: with Section 5's gamma_phi = 0.1 the robust term of this plant runs away
R3_SETS = ["controller_node.gamma_phi=0.001", "controller_node.epsilon=5.0"]

CONDITIONS = ("closed loop s^r D_L + N_L Hurwitz", "(17)", "(18)", "(19)", "(20)", "(14)", "(22)", "T^-1(s)")


@pytest.fixture(scope="module")
def r3_plant():
    """The example package's source on sys.path and on PYTHONPATH (for node processes)."""
    with on_python_path(EXAMPLE_SRC):
        yield R3_PLANT


# -- the designs ------------------------------------------------------------------------

@pytest.mark.parametrize("r, wb, order", [(1, 1.0, None), (1, 0.01, None), (1, 10.0, 1), (2, 3.0, None),
                                          (2, 0.01, None), (2, 10.0, None), (2, 1.0, 2), (2, 1.0, 3),
                                          (3, 2.0, None), (3, 0.01, None), (3, 10.0, None), (3, 1.0, 3)])
def test_synthesized_design_passes_every_strict_condition(r, wb, order):
    syn = synthesize(r, 2.0, wb, order)
    p = syn.controller_params()
    rep = check_design(p)
    assert rep.ok, rep.lines()
    for name in CONDITIONS:            # every condition was checked, and passed
        assert [c for c in rep.conditions if name in c.name and c.ok], name
    cert = spr_certificate(p)
    assert cert.ok, cert.line()
    # the linear loop is the one asked for: s^r D_L + N_L = (s + w_b)^(k + r), D_L monic
    k = syn.k
    assert k == (r - 1 if order is None else order) and len(p["nl_den"]) == k + 1 and p["nl_den"][0] == 1.0
    loop = np.polyadd(np.polymul(np.r_[1.0, np.zeros(r)], p["nl_den"]), p["nl_num"])
    np.testing.assert_allclose(loop, np.poly(np.full(k + r, -wb)), rtol=1e-6, atol=0)
    assert p["nl_den"][-1] > 0                                  # D_L(0) != 0: Gbar(0) > 0
    assert np.all(np.real(np.roots(p["t_num"])) < 0) and np.all(np.abs(np.imag(np.roots(p["t_num"]))) < 1e-6)
    gad0 = p["nad_num"][-1] / p["nad_den"][-1]
    assert gad0 == pytest.approx(4.0, rel=1e-6)                # the default G_ad(0)


def test_papers_design_still_fails_its_spr_condition():
    p = Scenario.load("robust").params()["controller_node"]
    rep = check_design(p)
    assert rep.failed() == ["Gbar = G T strictly positive real (16), (22)"]
    assert rep.min_re_gbar == pytest.approx(-0.007135, abs=5e-6) and rep.w_min_re_gbar == pytest.approx(0.309, abs=1e-3)
    cert = spr_certificate(p)
    assert not cert.ok and "R(0) = 0," in cert.value            # Gbar(0) = 0: D_L has the integrator s


def _dense_min_re(p):
    r = p["relative_degree"]
    num = np.polymul(np.polymul(p["nl_den"], p["nad_num"]), p["t_num"])
    den = np.polymul(p["nad_den"], np.polyadd(np.polymul(np.r_[1.0, np.zeros(r)], p["nl_den"]), p["nl_num"]))
    w = np.r_[0.0, np.logspace(-5, 6, 200_000)]
    re = np.real(np.polyval(num, 1j * w) / np.polyval(den, 1j * w)) * (1.0 + w ** 2)
    return float(re.min())


def test_spr_certificate_agrees_with_a_dense_frequency_sweep():
    """60 seeded random relative-degree-2 designs with a Hurwitz loop: the certificate
    passes exactly when Re Gbar(jw) (1 + w^2) stays positive over 200,000 frequencies
    (designs within 1e-6 of the SPR boundary are not decisive for a sweep and are counted
    apart; both outcomes must occur)."""
    seen, boundary = {True: 0, False: 0}, 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        a = rng.uniform(0.3, 3.0)
        loop = np.poly(-a * rng.uniform(0.5, 2.0, 3))
        p = {"relative_degree": 2, "nl_den": loop[:2], "nl_num": loop[2:], "nad_num": [1.0, rng.uniform(0.05, 5.0)],
             "nad_den": [1.0, rng.uniform(0.5, 30.0)], "t_num": [rng.uniform(0.05, 3.0), 1.0]}
        m = _dense_min_re(p)
        if abs(m) < 1e-6:
            boundary += 1
            continue
        assert spr_certificate(p).ok == (m > 0), (seed, m, spr_certificate(p).line())
        seen[m > 0] += 1
    assert seen[True] >= 5 and seen[False] >= 5 and boundary <= 10, (seen, boundary)


def test_synthesis_is_the_same_design_scaled_in_frequency():
    """Solved at w_b = 1 and scaled s -> s / w_b: G_ad(s) and T(s) at w_b are those at 1 of s / w_b."""
    one, four = synthesize(3, 2.0, 1.0), synthesize(3, 2.0, 4.0)
    s = np.array([0.3j, 2.0 + 1j, 7.0j])
    for num, den in (("nad_num", "nad_den"), ("t_num", None)):
        g1 = np.polyval(getattr(one, num), s) / (np.polyval(getattr(one, den), s) if den else 1.0)
        g4 = np.polyval(getattr(four, num), 4.0 * s) / (np.polyval(getattr(four, den), 4.0 * s) if den else 1.0)
        np.testing.assert_allclose(g4, g1, rtol=1e-6)


def test_choices_name_the_condition_that_drove_them():
    syn = synthesize(2, 2.0, 3.0)
    by = {c.name: c.reason for c in syn.choices}
    assert "(17)" in by["k = deg D_L"] and "(16)" in by["s^r D_L + N_L"] and "(22)" in by["N_L/D_L"]
    assert "(18)" in by["D_ad"] and "(20)" in by["T"] and "(22)" in by["N_ad"] and "(12)" in by["c"]


def test_the_packaged_corrected_design_is_what_the_synthesizer_writes():
    text = resolve_scenario("robust-synth").read_text()
    assert text == scenario_text(synthesize(2, 2.0, 3.0), "paper")
    assert "--bandwidth 3 --plant paper" in text.splitlines()[1]


# -- the command ------------------------------------------------------------------------

BAD = [
    (["--relative-degree", "0", "--c", "2", "--bandwidth", "1"], "--relative-degree", "1 to 5"),
    (["--relative-degree", "6", "--c", "2", "--bandwidth", "1"], "--relative-degree", "1 to 5"),
    (["--relative-degree", "two", "--c", "2", "--bandwidth", "1"], "--relative-degree", "int"),
    (["--relative-degree", "2", "--c", "0", "--bandwidth", "1"], "--c", "nonzero"),
    (["--relative-degree", "2", "--c", "nan", "--bandwidth", "1"], "--c", "nonzero"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "0"], "--bandwidth", "0.01 to 10 rad/s"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "100"], "--bandwidth", "0.01 to 10 rad/s"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "inf"], "--bandwidth", "0.01 to 10 rad/s"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "-1"], "--bandwidth", "0.01 to 10 rad/s"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--order", "0"], "--order", "1 to 3"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--filter-gain", "0"], "--filter-gain",
     "0.001 to 10000"),
    (["--relative-degree", "2", "--c", "2"], "--bandwidth", "needs"),
    (["--c", "2", "--bandwidth", "1"], "--relative-degree", "needs"),
    (["--relative-degree", "3", "--c", "2", "--bandwidth", "1"], "--plant", "relative degree 3"),
    (["--relative-degree", "3", "--c", "2", "--bandwidth", "1", "--plant", "paper"], "'paper'", "relative degree"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--plant", "nosuch"], "nosuch", "allowed"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--scenario", "robust"], "--scenario", "not with"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--set", "controller_node.nope=1"], "nope", ""),
    (["--relative-degree", "5", "--c", "2", "--bandwidth", "10", "--plant", "paper"], "nl_num", "allowed"),
    (["--relative-degree", "2", "--c", "2", "--bandwidth", "1", "--out", "/nonexistent/dir/x.yaml"],
     "/nonexistent/dir/x.yaml", ""),
]


@pytest.mark.parametrize("argv, name, allowed", BAD, ids=[" ".join(a) for a, _, _ in BAD])
def test_impossible_requests_exit_2_with_one_line(argv, name, allowed):
    code, out, err = run_cli(["design", "--synthesize", *argv])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and out == "", (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("nnac design: error: "), err
    assert name in lines[0] and allowed in lines[0], lines[0]
    assert "Traceback" not in err


def test_synthesis_options_need_synthesize():
    code, _, err = run_cli(["design", "--bandwidth", "3"])
    assert code == 2 and "only with --synthesize" in err and len(err.strip().splitlines()) == 1


def test_synthesize_without_out_prints_the_scenario_and_json_is_strict():
    code, out, _ = run_cli(["design", "--synthesize", "--relative-degree", "2", "--c", "2", "--bandwidth", "3"])
    assert code == 0 and out == scenario_text(synthesize(2, 2.0, 3.0), "paper")
    code, out, _ = run_cli(["design", "--synthesize", "--relative-degree", "1", "--c", "1", "--bandwidth", "2",
                            "--json"])
    rep = json.loads(out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert code == 0 and rep["ok"] is True and all(c["ok"] for c in rep["conditions"])
    assert rep["design"]["nl_num"] == [2.0] and rep["scenario"].startswith("# Synthesized design")


#: RMS(e) over the last 5 s of the 20 s unit step that a tracking run stays below.  Paper
#: plant: 100 seeds of robust-synth measured 0.0029-0.0039 (nominal, +-20 %: 0.0040), the
#: paper's own design 0.0074, and runs that diverge or do not track are above 0.1, so
#: 0.01 tells them apart with room for rounding.  r = 1 (first_order, measured ~0.0009 over
#: 3 seeds) and r = 3 (the lagged aeropendulum, ~2e-5 over 5 seeds): 0.005, 0.5 % of the step.
RMS_BOUND = {1: 0.005, 2: 0.01, 3: 0.005}


@pytest.mark.parametrize("r, c, wb, plant_key", [(1, 1.0, 2.0, None), (2, 2.0, 3.0, None), (3, 10.0, 2.0, "r3")])
def test_written_scenario_round_trips_and_tracks(r, c, wb, plant_key, tmp_path, request):
    out = tmp_path / f"synth-r{r}.yaml"
    argv = ["design", "--synthesize", "--relative-degree", str(r), "--c", str(c), "--bandwidth", str(wb),
            "--out", str(out)]
    if plant_key:
        argv += ["--plant", request.getfixturevalue("r3_plant")] + [a for s in R3_SETS for a in ("--set", s)]
    code, text, err = run_cli(argv)
    assert code == 0, err
    assert f"scenario written: {out}" in text and "[FAIL]" not in text
    code, text, err = run_cli(["design", "--strict", "--scenario", str(out)])
    assert code == 0 and "design PASSES the paper's conditions" in text, text + err
    code, text, err = run_cli(["sim", "--scenario", str(out), "--json"])
    m = json.loads(text)
    assert code == 0 and not m["diverged"] and m["steps"] == 10000, err
    assert m["rms_e_last5"] < RMS_BOUND[r], m["rms_e_last5"]


# -- through the network (slow) ---------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("which", ["robust-synth", "r3"])
def test_lockstep_network_runs_the_synthesized_design_as_nnac_sim(which, tmp_path, request):
    """robust-synth (the paper's plant) and a synthesized r = 3 design of the lagged
    aeropendulum, 3 s through the node network in lockstep: bit for bit ``nnac sim``."""
    if which == "r3":
        plant = request.getfixturevalue("r3_plant")
        scen = tmp_path / "synth-r3.yaml"
        scen.write_text(scenario_text(synthesize(3, 10.0, 2.0), plant, R3_SETS))
        scen = str(scen)
    else:
        scen = which
    res = simulate(Scenario.load(scen), 3.0)
    assert res.diverged_at is None and res.steps == 1500
    assert_lockstep_network_is_sim(Scenario.load(scen), 3.0, tmp_path / "bag", res)


# -- the report's section ---------------------------------------------------------------

def _fake_study(rms_fixed: float) -> dict:
    """A study's data with made-up figures, as nnac_ros.report.design.study returns them."""
    def design(label, scen, rms, nl_den):
        mc = {"success_rate": 1.0, "diverged_runs": [], "rms_e_last5": {"n": 100, "median": rms, "p5": rms, "p95": rms},
              "tv_u": {"n": 100, "median": 20.0}}
        return {"label": label, "scenario": scen, "overrides": [],
                "check": {"ok": nl_den[-1] != 0, "failed": [] if nl_den[-1] else ["Gbar SPR"], "min_re_gbar": -0.007,
                          "w_min_re_gbar": 0.3, "gbar0": 0.0,
                          "design": {"nl_num": [18.0], "nl_den": nl_den, "nad_num": [1.0], "nad_den": [1.0],
                                     "t_num": [1.0]}},
                "mc": {"0.0": mc, "0.2": mc},
                "envelope": [{"amplitude": a, "success_rate": float(a < 1.5), "rms_e_last5_median": rms}
                             for a in (1.0, 1.2, 1.5)]}
    return {"seeds": 100, "envelope_seeds": 10, "perturb": 0.2, "amplitudes": [1.0, 1.2, 1.5],
            "designs": [design("paper", "robust", 0.0074, [1.0, 7.0, 0.0]),
                        design("fixed", "robust", rms_fixed, [1.0, 7.0, 0.5]),
                        design("synth", "robust-synth", 0.0033, [1.0, 9.0])],
            "r3": {"check": {"ok": True, "failed": []}, "choices": ["k = deg D_L = 2: (17)"], "sets": [], "plant": "p",
                   "bandwidth": 2.0, "c": 10.0, "lockstep": None,
                   "offline": [{"rms_e_last5": 2e-5, "tv_u": 1.4, "diverged": False}],
                   "section5": {"robust": [{"diverged": True}], "adaptive": [{"diverged": False}]}}}


def test_the_report_section_states_its_scope_and_reads_its_verdict_from_the_figures():
    from nnac_ros.report.design import section
    text = section(_fake_study(0.0075))
    assert "## The paper's design and one that satisfies its conditions" in text
    assert "Monte Carlo 100 weight seeds" in text and "U[0.8, 1.2]" in text and "Relative degree 3" in text
    assert "by itself does not change what the controller does" in text
    assert "0.446 times the paper's" in text                    # 0.0033 / 0.0074
    assert "every run tracks up to a step of 1.2 (first divergence at 1.5)" in text
    text = section(_fake_study(0.02))                          # the minimal fix would change the behaviour
    assert "does not change" not in text and "changes its median RMS(e) by a factor 2.7" in text
