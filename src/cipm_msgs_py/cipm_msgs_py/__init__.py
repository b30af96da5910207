"""cipm_msgs_py: topic names, QoS, joint order, frames and message conversions."""
