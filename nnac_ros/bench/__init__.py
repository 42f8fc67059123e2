"""nnac_ros benchmarks: they print figures, they assert nothing (``nnac bench``).

Modules, each measuring code that ships in ``nnac_ros``:

``pingpong``  Float64 round trips between two processes, on rclpy's
              ``SingleThreadedExecutor`` (the baseline users compare with) and on the
              nodes' :class:`nnac_ros.ros.fastloop.FastLoop` and on rclpy's public
              ``rclpy.experimental.EventsExecutor``.
``floor``     the machine's floor for a paced loop at Td (``nnac bench floor``): an
              absolute-deadline sleep loop and a paced two-process ping-pong.
``network``   the node network in lockstep (steps/s with and without recording, the
              launcher's overhead, where the wall time goes) and in realtime
              (``bench_realtime``, beside the floor).
``core``      the controller step and the offline simulator.
``bags``      Float64 decoding and the analysis of a 20 s bag.
``studies``   Monte Carlo runs/s on a local process pool and on a Dask ``LocalCluster``.
``suite``     everything above, as ``nnac bench`` prints it and its ``--json`` object.
``foreign``   nnac's controller against the plain-rclpy plant of ``plain_rclpy_plant.py``.
``impair``    the loop on two hosts (``netrig``: network namespaces) through an impaired link.

``nnac bench`` (or ``python -m nnac_ros.bench``) runs them.
"""
