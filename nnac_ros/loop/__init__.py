"""The ROS-free parts of the node programs, unit-tested without DDS: who may command the
plant (:mod:`.pairing`) and the foreign-publisher policy on it (:mod:`.guard`), the
plant's start barrier (:mod:`.barrier`), the plant's lockstep step and realtime tick with
its summary (:mod:`.plant`), and every node's health as ``/diagnostics`` statuses
(:mod:`.diagnostics`).  They take plain values and callables, never rclpy objects; the
node programs wire them to topics, parameters and timers."""
