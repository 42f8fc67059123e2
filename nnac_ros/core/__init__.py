"""The ROS-free core of nnac_ros: LTI blocks, plants, reference, the robust adaptive
controller and Levant's sliding-mode controller, metrics, scenarios and the offline
simulator.  Imports numpy, scipy, yaml (scenario files) and, of the project, only
:mod:`nnac_ros.interface` (the node names); never rclpy."""
__all__ = [
    "ControllerParams", "ControlOutput", "LevantController", "RobustAdaptiveController", "make_controller",
    "DiscreteLTI", "ScalarFilter", "compute_metrics", "PaperPlant", "PlantSim", "make_plant", "Reference",
    "ReferenceParams", "Scenario", "list_scenarios", "resolve_scenario", "Run", "simulate",
]

# Lazy (PEP 562): ``import nnac_ros.core.params`` (every node and the launcher) must not
# pay for scipy.signal, which the package's controller imports: its import is a large part
# of a node's start-up CPU, with four processes starting at once (docs/benchmarks.md).
_WHERE = {"ControllerParams": "controller", "ControlOutput": "controller", "LevantController": "controller",
          "RobustAdaptiveController": "controller", "make_controller": "controller", "DiscreteLTI": "lti",
          "ScalarFilter": "lti", "compute_metrics": "metrics", "PaperPlant": "plant", "PlantSim": "plant",
          "make_plant": "plugins", "Reference": "reference", "ReferenceParams": "reference", "Scenario": "scenario",
          "list_scenarios": "scenario", "resolve_scenario": "scenario", "Run": "run", "simulate": "sim"}


def __getattr__(name: str):
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'nnac_ros.core' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value

