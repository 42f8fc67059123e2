"""The rclpy side of nnac_ros: what the nodes share (:mod:`.base`), their lean loop
(:mod:`.fastloop`) and ``main()`` (:mod:`.runner`), QoS and parameters, rclpy's private
API behind one door (:mod:`.rclpy_private`), the launcher (:mod:`.launch`), the recorder
(:mod:`.recorder`), ``nnac play`` (:mod:`.play`) and the ament layout (:mod:`.ament`).

Importing this package does not import rclpy; submodules that need it import it.
"""
