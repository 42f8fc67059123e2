"""The ROS-free core of nnac_ros: LTI blocks, plants, reference, the robust adaptive
controller and Levant's sliding-mode controller, metrics, scenarios and the offline
simulator.  Imports numpy, scipy, yaml (scenario files) and, of the project, only
:mod:`nnac_ros.interface` (the node names); never rclpy."""
from .controller import ControllerParams, ControlOutput, LevantController, RobustAdaptiveController, make_controller
from .lti import DiscreteLTI, ScalarFilter
from .metrics import compute_metrics
from .plant import PaperPlant, PlantSim, make_plant
from .reference import Reference, ReferenceParams
from .scenario import Scenario, list_scenarios, resolve_scenario
from .sim import SimResult, simulate

__all__ = [
    "ControllerParams", "ControlOutput", "LevantController", "RobustAdaptiveController", "make_controller",
    "DiscreteLTI", "ScalarFilter", "compute_metrics", "PaperPlant", "PlantSim", "make_plant", "Reference",
    "ReferenceParams", "Scenario", "list_scenarios", "resolve_scenario", "SimResult", "simulate",
]
