"""What every process of nnac_ros shares, without rclpy: the ROS environment of child
processes (:mod:`.env`), the network wait before ``rclpy.init`` (:mod:`.netwait`), the
command-line checks (:mod:`.args`), progress and protocol lines (:mod:`.progress`,
:mod:`.lines`), the per-step timestamps (:mod:`.stepstamps`) and the ``NNAC_*`` settings,
read in one place (:mod:`.settings`)."""
