"""The ROS-free parts of the node programs: who may command the plant (:mod:`.pairing`)
and every node's health as ``/diagnostics`` statuses (:mod:`.diagnostics`)."""
