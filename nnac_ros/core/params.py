"""The parameter schema of the network: every parameter of every node, with its
default, type, range, read-only flag and description, stated once; the one place where
values are checked (:func:`validate_node_params`, :class:`~.paramspec.Schema`).

Users: the ROS nodes declare each parameter with a descriptor from it
(:mod:`nnac_ros.ros.paramdecl`) and check run-time changes with it; the scenario files
are checked with it offline (:mod:`nnac_ros.core.scenario`); the objects of the core
take their fields and defaults from it (:class:`~.controller.ControllerParams` is
:data:`CONTROLLER_LAW`, :class:`~.reference.ReferenceParams` is
:data:`REFERENCE_SIGNAL`).

Here are the physics and the design, whose defaults are the paper's Section 5 values
(equation numbers are the paper's); what only the nodes read is in
:mod:`nnac_ros.core.node_params`.  ``SHARED`` parameters live under ``/**`` in a
scenario file and are declared by every node.
"""
from __future__ import annotations

import math

import numpy as np

from . import node_params as knobs
from .paramspec import ParamSpec, Rule, Schema, specs
from .plant import PLANTS
from .plugins import EXTRA_PLANTS, plant_problem

INF = math.inf

#: the sampled loop, the same for every node
LOOP = specs(
    ParamSpec("td", 0.002, "Sample time Td of the loop [s] (Section 5: 2 ms)", 1e-5, 1.0, read_only=True),
    ParamSpec("c", 2.0, "Gain of the model b_hat(y, u) = c*u, so u = v / c with v of (7) (Section 5: c = 2)",
              -1e6, 1e6, read_only=True),
    ParamSpec("relative_degree", 2, "Relative degree r of the plant (1)", 1, 5, read_only=True),
)

SHARED = {
    **LOOP,
    **specs(ParamSpec("duration", 20.0, "Length of the run [s]; 0 = run until stopped (nodes started by hand)",
                      0.0, 1e7, read_only=True)),
}

PLANT = specs(
    ParamSpec("plant", "paper", f"Plant model: a built-in one ({', '.join([*PLANTS, *EXTRA_PLANTS])}; mujoco "
              "needs the extra: pip install 'nnac-ros[mujoco]'), the name of an installed plug-in (entry-point "
              "group nnac_ros.plants) or module:Class (see nnac_ros.core.plugins)", read_only=True),
    ParamSpec("coefficients", [], "Plant coefficients k (empty = the model's nominal values; plant mujoco: scale "
              "factors, nominal 1, of its masses, damping and friction loss: nnac_ros/mujoco/plant.py)", -1e6, 1e6,
              read_only=True),
    ParamSpec("substeps", 4, "Integration sub-steps per sample: RK4 steps, or for plant mujoco the model's own "
              "integrator's steps (mj_step, timestep Td / substeps)", 1, 1000, read_only=True),
    ParamSpec("initial_state", [0.0, 0.0, 0.0], "Initial state x(0) (not given by the paper: 0; not read by plant "
              "mujoco, whose x(0) is mujoco_keyframe, mujoco_qpos, mujoco_qvel)", -1e6, 1e6, read_only=True),
    ParamSpec("divergence_bound", 1000.0, "Divergence guard: the run stops when |x_i| exceeds this (plant mujoco: "
              "its qpos, qvel and act)", 1e-6, 1e300, read_only=True),
)

#: the parameters of plant mujoco (nnac_ros/mujoco/plant.py, MujocoPlant.plant_parameters): set for any other
#: plant, they are refused
MUJOCO = specs(
    ParamSpec("mujoco_model", "", "plant mujoco: the MuJoCo model file (MJCF .xml or binary .mjb): a path, "
              "absolute or relative to the working directory, or pkg:PACKAGE/PATH for a file inside an installed "
              "Python package (pkg:nnac_ros/mujoco/models/pendulum.xml: the examples')", read_only=True),
    ParamSpec("mujoco_actuator", "", "plant mujoco: the actuator whose ctrl the controller's u drives (through "
              "u_map); every other actuator holds the ctrl of mujoco_keyframe (0 without one)", read_only=True),
    ParamSpec("mujoco_output", "", "plant mujoco: the output y: joint:NAME (the position of a hinge or slide "
              "joint) or sensor:NAME (a jointpos, jointvel, actuatorpos, actuatorvel, tendonpos or tendonvel "
              "sensor)", read_only=True),
    ParamSpec("u_map", "linear", "plant mujoco: the actuator's ctrl from u: linear (ctrl = u) or thrust "
              "(ctrl = u + 0.5 u |u|, a propeller's non-affine thrust, d ctrl/du = 1 + |u|)",
              choices=("linear", "thrust"), read_only=True),
    ParamSpec("mujoco_keyframe", "", "plant mujoco: the model's keyframe whose qpos, qvel, act and ctrl start the "
              "run (empty: the model's qpos0, at rest, ctrl 0)", read_only=True),
    ParamSpec("mujoco_qpos", [], "plant mujoco: x(0)'s joint positions qpos (nq values; empty: the keyframe's or "
              "qpos0)", -1e6, 1e6, read_only=True),
    ParamSpec("mujoco_qvel", [], "plant mujoco: x(0)'s joint velocities qvel (nv values; empty: the keyframe's or "
              "0)", -1e6, 1e6, read_only=True),
)

REFERENCE = specs(
    ParamSpec("signal", "step", "Command before the pre-filter", choices=("step", "sine", "square")),
    ParamSpec("amplitude", 1.0, "Command amplitude (Section 5: a unit step)", -1e6, 1e6),
    ParamSpec("start_time", 0.0, "Time of the step / start of the sine or square [s]", 0.0, 1e7),
    ParamSpec("frequency", 0.1, "Frequency of the sine or square [Hz]", 1e-6, 1e3),
    ParamSpec("offset", 0.0, "Constant added to the command", -1e6, 1e6),
    ParamSpec("filter_num", [2.0], "Pre-filter numerator [b0] (Section 5: 2)", -1e6, 1e6, read_only=True,
              polynomial=True),
    ParamSpec("filter_den", [1.0, 1.6, 2.0], "Pre-filter denominator, highest power first "
              "(Section 5: s^2 + 1.6 s + 2)", -1e6, 1e6, read_only=True, polynomial=True),
)

CONTROLLER = specs(
    ParamSpec("mode", "robust", "linear (uL), adaptive (uL + u_ad), robust (uL + u_ad + uR), smc (Levant)",
              choices=("linear", "adaptive", "robust", "smc"), read_only=True),
    ParamSpec("nl_num", [18.0, 16.0, 12.0], "Compensator numerator N_L (13)", -1e6, 1e6, read_only=True,
              polynomial=True),
    ParamSpec("nl_den", [1.0, 7.0, 0.0], "Compensator denominator D_L (13)", -1e6, 1e6, read_only=True,
              polynomial=True),
    ParamSpec("nad_num", [50.0, 300.0, 300.0], "Error filter numerator N_ad (14)", -1e6, 1e6, read_only=True,
              polynomial=True),
    ParamSpec("nad_den", [1.0, 30.0, 200.0], "Error filter denominator D_ad (14)", -1e6, 1e6, read_only=True,
              polynomial=True),
    ParamSpec("t_num", [0.5, 1.0], "T(s) of (20)-(22); the regressors are filtered by 1/T(s) (44)", -1e6, 1e6,
              read_only=True, polynomial=True),
    ParamSpec("hidden", 20, "Hidden tanh neurons m (Lemma 1; Section 5: 20)", 1, 1000, read_only=True),
    ParamSpec("n1", 4, "Tapped-delay-line length n1 of (26) (n1 >= r + 1)", 2, 50, read_only=True),
    ParamSpec("gamma_w", 0.9, "Learning rate of w (47) (Section 5: 0.9)", 0.0, 1e6),
    ParamSpec("gamma_v", 0.9, "Learning rate of V (47) (Section 5: 0.9)", 0.0, 1e6),
    ParamSpec("gamma_phi", 0.1, "Learning rate of phi (47) (Section 5: 0.1)", 0.0, 1e6),
    ParamSpec("robust_fn", "tanh", "Approximation of sgn in uR (39), (56)", choices=("sgn", "sat", "tanh", "frac")),
    ParamSpec("robust_form", "bounded", "Gain g of uR (39): 'paper' = (2 + ||V||_F + ||w||)(1 + ||zeta||) + |phi| "
              "as printed (Lemma 3); 'bounded' = the same with min(||zeta||, zeta_max), which caps the "
              "uR -> zeta -> g -> uR loop (see nnac_ros.core.controller.robust_gain)",
              choices=("paper", "bounded")),
    ParamSpec("zeta_max", 5.0, "Bound on ||zeta|| inside g for robust_form = bounded", 1e-6, 1e6),
    ParamSpec("epsilon", 0.9, "Width eps of sat(e/eps) and tanh(e/eps) (56) (Section 5: 0.9)", 1e-9, 1e6),
    ParamSpec("delta", 0.5, "delta of e/(|e| + delta), Remark 2", 1e-9, 0.999999),
    ParamSpec("weight_scale", 0.1, "Std. dev. of the initial random weights (paper: 'small')", 0.0, 1e3,
              read_only=True),
    ParamSpec("seed", 0, "Seed of the initial weights", 0, 2**31 - 1, read_only=True),
    ParamSpec("phi0", 0.0, "Initial robust gain phi(0) of (47) (not given by the paper: 0)", 0.0, 1e6,
              read_only=True),
    ParamSpec("smc_alpha", 1.0, "Levant controller gain alpha (Section 5: 1)", 1e-9, 1e6),
    ParamSpec("smc_l", 40.0, "Levant differentiator parameter L (Section 5: 40)", 1e-9, 1e9),
    ParamSpec("smc_derivative", "z1", "Levant: estimate of s' fed to the control law: z1 (Levant 2003, the "
              "differentiator's second state) or z0_dot (Levant 1998, the right-hand side z0' of the first equation)",
              choices=("z1", "z0_dot")),
    ParamSpec("u_min", -100.0, "Lower actuator limit", -1e9, 1e9),
    ParamSpec("u_max", 100.0, "Upper actuator limit", -1e9, 1e9),
    ParamSpec("input_bound", 1.0e6, "Inputs (y, reference) beyond this magnitude are rejected", 0.0, 1e300),
)


def _pick(section: dict, *names: str) -> dict:
    return {n: section[n] for n in names}


def _hurwitz(den) -> bool:
    return bool(np.all(np.real(np.roots(den)) < 0))


CONTROLLER_RULES = (
    Rule(("u_min", "u_max"), lambda lo, hi: None if lo < hi else f"must be < u_max = {hi}"),
    Rule(("n1", "relative_degree"), lambda n1, r: None if n1 >= r + 1 else
         f"is invalid; allowed: integer >= relative_degree + 1 = {r + 1} (the delay lines of (26))"),
)

REFERENCE_RULES = (
    Rule(("filter_num",), lambda b: None if len(b) == 1 else
         "is invalid; allowed: a constant gain [b0] (an all-pole pre-filter)"),
    Rule(("filter_den", "relative_degree"), lambda d, r: None if len(d) - 1 >= r else
         f"is invalid (order {len(d) - 1}); allowed: order >= the relative degree ({r}), to give yd^(r) "
         "from its state"),
    Rule(("filter_den",), lambda d: None if d[0] != 0 else
         "is invalid (zero leading coefficient); allowed: a nonzero leading coefficient"),
    Rule(("filter_den",), lambda d: None if _hurwitz(d) else
         "is invalid (not Hurwitz); allowed: a stable pre-filter, every root with Re < 0"),
)

def _plant_rule(spec, k, r, x0, *options):
    """:func:`~.plugins.plant_problem` with the plant-specific parameters (:data:`MUJOCO`)."""
    return plant_problem(spec, k, r, x0, dict(zip(MUJOCO, options)), {n: s.value for n, s in MUJOCO.items()})


#: the plant spec must name a plant that builds with these coefficients and options, of this relative degree
#: (resolved, so skipped where the plant does not run: :class:`~.scenario.Scenario`'s ``nodes``)
PLANT_RULES = (
    Rule(("plant", "coefficients", "relative_degree", "initial_state", *MUJOCO), _plant_rule),
)

#: the fields of :class:`~nnac_ros.core.controller.ControllerParams`: the control law
CONTROLLER_LAW = Schema("controller_node", {**LOOP, **CONTROLLER}, CONTROLLER_RULES)
#: the fields of :class:`~nnac_ros.core.reference.ReferenceParams`: the reference generator
REFERENCE_SIGNAL = Schema("reference_node", {**REFERENCE, **_pick(LOOP, "relative_degree", "td")}, REFERENCE_RULES)

#: what each node declares: the physics and design above, then its node-only knobs
NODE_SCHEMAS = {
    "plant_node": Schema("plant_node", {**SHARED, **knobs.SHARED, **PLANT, **MUJOCO, **knobs.PLANT}, PLANT_RULES),
    "reference_node": Schema("reference_node", {**SHARED, **knobs.SHARED, **REFERENCE}, REFERENCE_RULES),
    "controller_node": Schema("controller_node", {**SHARED, **knobs.SHARED, **CONTROLLER, **knobs.CONTROLLER},
                              CONTROLLER_RULES),
    "recorder_node": Schema("recorder_node", {**SHARED, **knobs.SHARED, **knobs.RECORDER,
                                              "plant": PLANT["plant"].but(
                                                  description="Plant model (sets the state topics to expect)")}),
}

#: node -> {name: ParamSpec}
NODE_SPECS = {node: s.specs for node, s in NODE_SCHEMAS.items()}


#: plant_node's schema without the rules that resolve the plant: for a scenario whose plant runs elsewhere
PLANT_NODE_UNRESOLVED = Schema("plant_node", NODE_SCHEMAS["plant_node"].specs, ())


def validate_node_params(node: str, values: dict, *, partial: bool = False, resolve_plant: bool = True) -> dict:
    """Check and coerce ``values`` against the node's schema; fill defaults unless
    ``partial``.  Unknown names are an error (a typo must not pass silently).
    ``resolve_plant=False``: the plant's parameters are checked by type and range only,
    its spec not resolved (a plant that runs elsewhere need not be installed here)."""
    if node == "plant_node" and not resolve_plant:
        return PLANT_NODE_UNRESOLVED.validate(values, partial=partial)
    return NODE_SCHEMAS[node].validate(values, partial=partial)
