"""controller_node: the NN robust adaptive controller (and linear, adaptive-only, Levant SMC)."""
