"""The Weiss WSG 50 gripper: its binary protocol (:mod:`.protocol`, pure), the TCP client
(:mod:`.client`) and the :class:`letac.interfaces.Gripper` on it (:mod:`.gripper`), and a simulated
gripper: the socket-free device (:mod:`.sim_device`, bytes in, replies out) and its TCP server
(:mod:`.sim_server`)."""
