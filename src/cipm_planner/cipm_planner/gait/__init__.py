"""Walking-pattern generation with the LIPM, CIPM and IPM pendulum models (no rclpy)."""

from cipm_planner.gait.trajectory import Footstep, SupportPhase, WalkTrajectory

__all__ = ["Footstep", "SupportPhase", "WalkTrajectory"]
