"""Studies over many closed loops: the one runner (:mod:`.runner`) behind ``nnac
montecarlo`` (:mod:`.montecarlo`) and ``nnac sweep`` (:mod:`.sweep`), and ``nnac soak``
(:mod:`.soak`), a long realtime run through the node network."""
