"""``python -m nnac_ros.ros.ament install|check`` and ``exec NODE`` (what the wrappers in
``lib/`` run): :func:`nnac_ros.ros.ament.main`.  The module became a package with the layout
by concern; ``-m`` runs a package through its ``__main__``."""
import sys

from nnac_ros.ros.ament import main

sys.exit(main())
