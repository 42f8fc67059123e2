"""ROS 2 infrastructure of nnac_ros: child-process environments, benchmarks, helpers.

Importing this package does not import rclpy; submodules that need it import it lazily.
"""
from __future__ import annotations

from .env import ensure_local_discovery, pick_domain_id, release_domain_id, ros_env

__all__ = ["ensure_local_discovery", "pick_domain_id", "release_domain_id", "ros_env"]
