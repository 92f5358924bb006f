"""Shared pieces of the RtHT node graph.

Pure modules (no rclpy import): :mod:`rtht_common.second_order`,
:mod:`rtht_common.lockstep`, :mod:`rtht_common.params`, :mod:`rtht_common.errors`.
ROS helpers (import rclpy): :mod:`rtht_common.ros`.
"""
