"""``python -m benchmarks [ARGS]``: the same as ``nnac bench [ARGS]``."""
import sys

from .suite import main

sys.exit(main())
