"""A Foxglove WebSocket bridge for the dock suite: the live graph in the Foxglove app.

Pure parts (no rclpy): :mod:`.protocol` (the foxglove.websocket.v1 messages),
:mod:`.outbox` (a client's bounded queue with drop counting), :mod:`.channels`
(which topics are advertised, with their ros2msg schemas) and :mod:`.server` (the
WebSocket server on the ``websockets`` library). The ROS side is :mod:`.bridge_node`.
"""
