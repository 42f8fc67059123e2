"""``python -m nnac_ros.cli [ARGS]``: the same as ``nnac [ARGS]``."""
import sys

from nnac_ros.cli.main import main

sys.exit(main())
