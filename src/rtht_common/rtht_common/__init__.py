"""Shared pieces of the RtHT node graph.

Pure modules (no rclpy import): :mod:`rtht_common.second_order`,
:mod:`rtht_common.lockstep`, :mod:`rtht_common.params`, :mod:`rtht_common.errors`.
ROS helpers (import rclpy): :mod:`rtht_common.ros`.

Every process that imports this package uses :mod:`rtht_common.rosidl_light` (message type support without
rosidl's code generator: about 0.1 s of each process's start).
"""
from rtht_common import rosidl_light as _rosidl_light

_rosidl_light.install()
