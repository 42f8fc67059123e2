"""``python -m nnac_ros.bench [ARGS]``: the same as ``nnac bench [ARGS]``.  It execs the CLI
rather than importing it: ``nnac bench`` runs this package, so the package must not
import the CLI back (no circle between the floors)."""
import os
import sys

os.execv(sys.executable, [sys.executable, "-m", "nnac_ros.cli", "bench", *sys.argv[1:]])
