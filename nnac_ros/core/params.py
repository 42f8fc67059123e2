"""Parameter schema of the three nodes: one table, used by the ROS nodes (to declare
each parameter with a descriptor: type, range, description) and by the core and the
offline simulator (to validate the same values the same way).

``SHARED`` parameters live under ``/**`` in a scenario file and are declared by every
node that uses them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

INF = math.inf


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    lo: float | None = None         # inclusive range for numbers (and array elements)
    hi: float | None = None
    choices: tuple | None = None    # for strings
    read_only: bool = False         # structural: changing it at run time is refused

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "integer"
        if isinstance(d, float):
            return "double"
        if isinstance(d, str):
            return "string"
        if isinstance(d, (list, tuple)) and d and all(isinstance(v, str) for v in d):
            return "string_array"
        if isinstance(d, (list, tuple)):
            return "double_array"
        raise TypeError(self.name)

    def allowed(self) -> str:
        if self.choices:
            return " | ".join(self.choices)
        if self.lo is not None or self.hi is not None:
            return f"[{self.lo if self.lo is not None else '-inf'}, {self.hi if self.hi is not None else 'inf'}]"
        return self.kind

    def check(self, value, node: str = "") -> Any:
        """Return the value coerced to the spec's type, or raise ``ValueError`` naming
        the parameter, the value and the allowed range."""
        where = f"{node}: " if node else ""

        def bad(why=""):
            return ValueError(f"{where}parameter '{self.name}' = {value!r} is invalid{why}; "
                              f"allowed: {self.kind} {self.allowed()}")

        k = self.kind
        if k == "bool":
            if not isinstance(value, bool):
                raise bad()
            return value
        if k == "string":
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise bad()
            return value
        if k == "string_array":
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                raise bad()
            return tuple(value)
        if k == "integer":
            if isinstance(value, bool) or not isinstance(value, int):
                if isinstance(value, float) and value.is_integer():
                    value = int(value)
                else:
                    raise bad()
            vals = [value]
        elif k == "double":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad()
            value = float(value)
            vals = [value]
        else:
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                value = [value]
            if not isinstance(value, (list, tuple)) or any(
                    isinstance(v, bool) or not isinstance(v, (int, float)) for v in value):
                raise bad()
            value = tuple(float(v) for v in value)
            vals = list(value)
        for v in vals:
            if not math.isfinite(v):
                raise bad(" (not finite)")
            if (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                raise bad(" (out of range)")
        return value


def _specs(*specs: ParamSpec) -> dict[str, ParamSpec]:
    return {s.name: s for s in specs}


SHARED = _specs(
    ParamSpec("td", 0.002, "Sample time Td of the loop [s] (Section 5: 2 ms)", 1e-5, 1.0, read_only=True),
    ParamSpec("c", 2.0, "Gain of the model b_hat(y, u) = c*u (Section 5: c = 2)", -1e6, 1e6, read_only=True),
    ParamSpec("relative_degree", 2, "Relative degree r of the plant", 1, 5, read_only=True),
    ParamSpec("duration", 20.0, "Length of the run [s]; 0 = run until stopped (nodes started by hand)", 0.0, 1e7,
              read_only=True),
    ParamSpec("recording", False, "A recorder is part of the network: every publisher waits until it is "
              "matched by the recorder before the run starts, so that no message is missed", read_only=True),
    ParamSpec("timing", "lockstep", "lockstep: simulated time, the plant waits for each u; "
              "realtime: 2 ms wall-clock timer, zero-order hold", choices=("lockstep", "realtime"), read_only=True),
)

PLANT = _specs(
    ParamSpec("plant", "paper", "Plant model", choices=("paper", "paper_unmodelled", "first_order"), read_only=True),
    ParamSpec("coefficients", [], "Plant coefficients k (empty = the model's nominal values)", -1e6, 1e6,
              read_only=True),
    ParamSpec("substeps", 4, "RK4 sub-steps per sample", 1, 1000, read_only=True),
    ParamSpec("initial_state", [0.0, 0.0, 0.0], "Initial state x(0)", -1e6, 1e6, read_only=True),
    ParamSpec("divergence_bound", 1000.0, "Divergence guard: the run stops when |x_i| exceeds this", 1e-6, 1e300,
              read_only=True),
    ParamSpec("u_bound", 1.0e6, "Inputs u with |u| above this are rejected like non-finite ones", 0.0, 1e300),
    ParamSpec("wait_for", ["controller_node", "reference_node"], "Nodes whose readiness (on /nnac/ready) the "
              "plant waits for before its first step", read_only=True),
    ParamSpec("u_timeout_periods", 25, "realtime: once the u the plant holds is this many periods old (no "
              "fresh u), apply the safe input u = 0", 1, 1000000, read_only=True),
)

REFERENCE = _specs(
    ParamSpec("signal", "step", "Command before the pre-filter", choices=("step", "sine", "square")),
    ParamSpec("amplitude", 1.0, "Command amplitude", -1e6, 1e6),
    ParamSpec("start_time", 0.0, "Time of the step / start of the sine or square [s]", 0.0, 1e7),
    ParamSpec("frequency", 0.1, "Frequency of the sine or square [Hz]", 1e-6, 1e3),
    ParamSpec("offset", 0.0, "Constant added to the command", -1e6, 1e6),
    ParamSpec("filter_num", [2.0], "Pre-filter numerator [b0] (Section 5: 2)", -1e6, 1e6, read_only=True),
    ParamSpec("filter_den", [1.0, 1.6, 2.0], "Pre-filter denominator, highest power first "
              "(Section 5: s^2 + 1.6 s + 2)", -1e6, 1e6, read_only=True),
)

CONTROLLER = _specs(
    ParamSpec("mode", "robust", "linear (uL), adaptive (uL + u_ad), robust (uL + u_ad + uR), smc (Levant)",
              choices=("linear", "adaptive", "robust", "smc"), read_only=True),
    ParamSpec("nl_num", [18.0, 16.0, 12.0], "Compensator numerator N_L (13)", -1e6, 1e6, read_only=True),
    ParamSpec("nl_den", [1.0, 7.0, 0.0], "Compensator denominator D_L (13)", -1e6, 1e6, read_only=True),
    ParamSpec("nad_num", [50.0, 300.0, 300.0], "Error filter numerator N_ad (14)", -1e6, 1e6, read_only=True),
    ParamSpec("nad_den", [1.0, 30.0, 200.0], "Error filter denominator D_ad (14)", -1e6, 1e6, read_only=True),
    ParamSpec("t_num", [0.5, 1.0], "T(s) of (20)-(22); the regressors are filtered by 1/T(s) (44)", -1e6, 1e6,
              read_only=True),
    ParamSpec("hidden", 20, "Hidden tanh neurons m", 1, 1000, read_only=True),
    ParamSpec("n1", 4, "Tapped-delay-line length n1 of (26) (n1 >= r + 1)", 2, 50, read_only=True),
    ParamSpec("gamma_w", 0.9, "Learning rate of w (47)", 0.0, 1e6),
    ParamSpec("gamma_v", 0.9, "Learning rate of V (47)", 0.0, 1e6),
    ParamSpec("gamma_phi", 0.1, "Learning rate of phi (47)", 0.0, 1e6),
    ParamSpec("robust_fn", "tanh", "Approximation of sgn in uR (39), (56)", choices=("sgn", "sat", "tanh", "frac")),
    ParamSpec("robust_form", "bounded", "Gain g of uR (39): 'paper' = (2 + ||V||_F + ||w||)(1 + ||zeta||) + |phi| "
              "as printed (Lemma 3); 'bounded' = the same with min(||zeta||, zeta_max), which caps the "
              "uR -> zeta -> g -> uR loop (see nnac_ros.core.controller.robust_gain)",
              choices=("paper", "bounded")),
    ParamSpec("zeta_max", 5.0, "Bound on ||zeta|| inside g for robust_form = bounded", 1e-6, 1e6),
    ParamSpec("epsilon", 0.9, "Width eps of sat(e/eps) and tanh(e/eps) (56)", 1e-9, 1e6),
    ParamSpec("delta", 0.5, "delta of e/(|e| + delta), Remark 2", 1e-9, 0.999999),
    ParamSpec("weight_scale", 0.1, "Std. dev. of the initial random weights (paper: 'small')", 0.0, 1e3,
              read_only=True),
    ParamSpec("seed", 0, "Seed of the initial weights", 0, 2**31 - 1, read_only=True),
    ParamSpec("phi0", 0.0, "Initial robust gain phi(0)", 0.0, 1e6, read_only=True),
    ParamSpec("smc_alpha", 1.0, "Levant controller gain alpha (Section 5: 1)", 1e-9, 1e6),
    ParamSpec("smc_l", 40.0, "Levant differentiator parameter L (Section 5: 40)", 1e-9, 1e9),
    ParamSpec("smc_derivative", "z1", "Levant: estimate of s' fed to the control law: z1 (Levant 2003, the "
              "differentiator's second state) or z0_dot (Levant 1998, the right-hand side z0' of the first equation)",
              choices=("z1", "z0_dot")),
    ParamSpec("u_min", -100.0, "Lower actuator limit", -1e9, 1e9),
    ParamSpec("u_max", 100.0, "Upper actuator limit", -1e9, 1e9),
    ParamSpec("input_bound", 1.0e6, "Inputs (y, reference) beyond this magnitude are rejected", 0.0, 1e300),
    ParamSpec("y_timeout", 0.5, "realtime: stop publishing u when no y came for this long [s]", 1e-4, 1e6),
    ParamSpec("strict_design", False, "Refuse to start when the design check fails"),
)

RECORDER = _specs(
    ParamSpec("output", "", "Bag directory to create (must not exist, or be empty)", read_only=True),
    ParamSpec("plant", "paper", "Plant model (sets the state topics to expect)",
              choices=("paper", "paper_unmodelled", "first_order"), read_only=True),
    ParamSpec("flush_period", 1.0, "Flush the bag file this often [s] (bounds the loss on SIGKILL)", 0.01, 3600.0),
    ParamSpec("params_file", "", "Parameters file of the run, stored in the bag (custom_data nnac.params) so that "
              "`nnac analyze --replay` can re-run it offline", read_only=True),
)

NODE_SPECS = {
    "plant_node": {**SHARED, **PLANT},
    "reference_node": {**SHARED, **REFERENCE},
    "controller_node": {**SHARED, **CONTROLLER},
    "recorder_node": {**SHARED, **RECORDER},
}


def validate_node_params(node: str, values: dict, *, partial: bool = False) -> dict:
    """Check and coerce ``values`` against the node's schema; fill defaults unless
    ``partial``.  Unknown names are an error (a typo must not pass silently)."""
    specs = NODE_SPECS[node]
    unknown = sorted(set(values) - set(specs))
    if unknown:
        raise ValueError(f"{node}: unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(specs))}")
    out = {} if partial else {k: s.default for k, s in specs.items()}
    for k, v in values.items():
        out[k] = specs[k].check(v, node)
    if node == "controller_node" and not partial:
        if out["u_min"] >= out["u_max"]:
            raise ValueError(f"controller_node: parameter 'u_min' = {out['u_min']} must be < u_max = {out['u_max']}")
        if out["n1"] < out["relative_degree"] + 1:
            raise ValueError(f"controller_node: parameter 'n1' = {out['n1']} is invalid; "
                             f"allowed: integer >= relative_degree + 1 = {out['relative_degree'] + 1}")
    return out
