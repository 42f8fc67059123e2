"""nnac_ros: neural-network robust adaptive control as a ROS 2 node network."""
__version__ = "0.1.0"
