"""Offline analysis of recorded or simulated runs (ROS-free): a bag aligned into per-step
arrays and its metrics (:mod:`.runs`), the exact replay of a bag through the core
(:mod:`.replay`) and the paper's figures (:mod:`.plots`)."""
