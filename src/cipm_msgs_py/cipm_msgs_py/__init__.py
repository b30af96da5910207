"""cipm_msgs_py: topic names, QoS, joint order, frames and message conversions.

Submodules:
    names: topic, service, frame and node names, ``JOINT_NAMES`` (pure).
    arrays: array containers of message contents and their checks (pure).
    qos: the QoS profile of every topic (rclpy).
    convert: message <-> array conversions (ROS message types).
    markers: the footstep plan as Path and MarkerArray messages (ROS message types).
    params: frozen dataclasses as validated ROS parameters (rclpy).
"""

from cipm_msgs_py.names import JOINT_NAMES, NUM_JOINTS, REFERENCE_POINT_NAMES

__all__ = ["JOINT_NAMES", "NUM_JOINTS", "REFERENCE_POINT_NAMES"]
