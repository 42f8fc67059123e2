"""``python -m nnac_ros.ros.ament``: what the ``lib/nnac_ros/<node>`` wrappers run."""
import sys

from nnac_ros.ros.ament import main

sys.exit(main())
