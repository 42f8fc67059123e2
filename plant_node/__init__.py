"""plant_node: the simulated plant at Td = 2 ms, lockstep or realtime."""
