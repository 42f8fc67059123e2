"""reference_node: publishes yd and its derivatives up to the relative degree."""
