"""Example plant plug-ins for nnac_ros (see ``plants``): installed, they are found by
name through the entry-point group ``nnac_ros.plants``; uninstalled, a scenario can
still name them as ``nnac_example_plants.plants:AeroPendulum``."""
from .plants import AeroPendulum, LaggedAeroPendulum

__all__ = ["AeroPendulum", "LaggedAeroPendulum"]
