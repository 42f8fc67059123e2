"""The report's verdicts (nnac_ros.report.verdicts, and the sensitivity and design
studies' own), each with data that makes it hold and data that makes it fail."""
from nnac_ros.report import verdicts as V


def _windows(rms_at_20, rms_end):
    return [{"t0": t0, "t1": t0 + 5.0, "rms": rms_at_20 if t0 < 100 else rms_end, "amplitude": 0.01}
            for t0 in (0.0, 20.0, 100.0, 195.0)]


def test_claim1_the_linear_loop_is_unstable_not_almost():
    assert V.claim1({"diverged": True}) is None          # partly: unstable, not "almost"
    assert V.claim1({"diverged": False}) is True


def test_claim2_adaptive_must_stay_bounded():
    assert V.claim2_adaptive({"diverged": False}) is True
    assert V.claim2_adaptive({"diverged": True}) is False


def test_claim2_robust_asymptotic_tracking_from_the_long_run():
    decays = {"windows": _windows(0.006, 0.002), "power": 0.6, "diverged_at": None}
    assert V.claim2_robust(decays) is True
    assert V.claim2_robust({**decays, "windows": _windows(0.006, 0.004)}) is None    # not halved
    assert V.claim2_robust({**decays, "power": -0.1}) is None
    assert V.claim2_robust({**decays, "diverged_at": 150.0}) is None


def test_claim3_u_ad_follows_delta_in_size_in_shape_or_not():
    def c(slope, corr):
        return {"slope": slope, "corr": corr}
    assert V.follows(c(0.97, 0.9999)) is True
    assert V.follows(c(0.26, 0.995)) is None              # in shape, not in size
    assert V.follows(c(0.97, 0.5)) is False
    assert V.claim3({"u_ad": c(0.26, 0.995), "u_ad_minus_u_r": c(0.97, 0.9999)}) == (None, True)


def test_claim4_smoother_after_the_transient():
    assert V.claim4(13.2, 6.1) is True
    assert V.claim4(6.1, 13.2) is False


def test_claim5_weights_bounded():
    ok = {"diverged": False, "w_norm_max": 0.48, "v_norm_max": 1.3}
    assert V.claim5(ok) is True
    assert V.claim5({**ok, "diverged": True}) is False
    assert V.claim5({**ok, "v_norm_max": float("inf")}) is False


def test_claim6_compensates_the_unmodelled_state():
    assert V.claim6({"diverged": False, "rms_e_last5": 0.0075}) is True
    assert V.claim6({"diverged": False, "rms_e_last5": 0.05}) is False
    assert V.claim6({"diverged": True, "rms_e_last5": None}) is False


def test_claim7_levant_tracks_at_alpha3_and_below_the_edge_of_alpha1():
    assert V.claim7({"diverged": True}, {"diverged": False}, {"amplitude": 0.4}) == (False, True, True)
    assert V.claim7({"diverged": False}, {"diverged": True}, None) == (True, None, False)


def test_envelope_edge_and_lookups():
    env = {"label": "x", "amplitudes": [{"amplitude": a, "success_rate": s}
                                        for a, s in ((0.1, 1.0), (0.4, 1.0), (0.45, 0.5), (0.6, 1.0))]}
    ok, fail = V.edge(env)
    assert ok["amplitude"] == 0.4 and fail["amplitude"] == 0.45      # 0.6 tracks again, but is above the edge
    assert V.edge({"amplitudes": [{"amplitude": 1.0, "success_rate": 1.0}]})[1] is None
    assert V.at(env, 0.45)["success_rate"] == 0.5 and V.at(env, 0.5) is None
    assert V.envelope({"envelopes": [env]}, "x") is env


def test_sensitivity_conclusions_partly_or_not():
    from nnac_ros.report import sensitivity as R

    def sweep(rates):
        return {"cells": [{"factor": f, "success_rate": s, "rms_e_last5_median": 0.01}
                          for f, s in zip((0.25, 0.5, 1.0, 2.0, 4.0), rates)]}
    data = {"laws": [["robust", "g bounded"]], "constants": [{"key": "k", "label": "k (1)"}]}
    flat = {**data, "sweeps": {"robust": {"k": sweep((1.0, 1.0, 1.0, 1.0, 0.0))}}}
    c = R.conclusions(flat)
    assert c["verdict"] == "Partly" and c["insensitive"] == ["k (1)"] and c["lost"] == []
    steep = {**data, "sweeps": {"robust": {"k": sweep((1.0, 0.5, 1.0, 0.5, 1.0))}}}
    c = R.conclusions(steep)
    assert c["verdict"] == "Does not hold" and c["lost"] == [("k (1)", ["g bounded"])]


def test_design_conditions_alone_change_nothing_or_something():
    from nnac_ros.report.design import conditions_alone_change_nothing

    def design(median):
        return {"mc": {"0.0": {"rms_e_last5": {"n": 5, "median": median}}}}
    assert conditions_alone_change_nothing({"designs": [design(0.0074), design(0.0076), design(0.003)]})
    assert not conditions_alone_change_nothing({"designs": [design(0.0074), design(0.02), design(0.003)]})
    assert not conditions_alone_change_nothing({"designs": [design(0.0074), {"mc": {"0.0": {"rms_e_last5": {}}}},
                                                            design(0.003)]})
