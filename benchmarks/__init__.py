"""nnac_ros benchmarks: they print figures, they assert nothing.  Not installed (the
package lives in the source checkout only); ``nnac bench`` finds and runs it.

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

Run from the checkout root: ``nnac bench`` (or ``python -m benchmarks``).
"""
from pathlib import Path

#: the source checkout that holds this package (children run with it on PYTHONPATH)
ROOT = Path(__file__).resolve().parents[1]
NNAC_BENCHMARKS = True      # the marker ``nnac bench`` checks before importing this package
