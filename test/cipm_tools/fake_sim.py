"""A stand-in clock master for runner and energy-monitor tests (not a test module).

Publishes /clock and /joint_states (12 joints, deterministic torques, see ``torques``) for
``--steps`` physics steps of ``--dt`` as soon as ``--clock-subscribers`` /clock subscribers
(and, with ``--wait-states``, a /joint_states subscriber) have matched, as fast as possible,
then idles until SIGINT and exits 0. With ``--plan``, it first publishes one /gait/reference
chunk over the same time span that ends standing at rest (what the planner's last chunk looks
like), so the runner's end-of-walk rule sees a complete plan.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

import numpy as np


def torques(k: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocities [rad/s] and torques [N·m] of step k, shape (len(k), 12)."""
    t = np.asarray(k, dtype=float)[:, None] * dt
    joint = np.arange(12)[None, :]
    velocity = np.cos(2 * np.pi * 1.25 * t + joint)
    effort = (0.2 + 0.1 * joint) * np.sin(2 * np.pi * 1.25 * t + 0.5 * joint)
    return velocity, effort


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--dt", type=float, default=0.002)
    parser.add_argument("--wait-states", action="store_true")
    parser.add_argument("--clock-subscribers", type=int, default=1)
    parser.add_argument("--plan", action="store_true")
    args, _ = parser.parse_known_args()

    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from cipm_msgs_py import convert, names
    from cipm_msgs_py.arrays import ReferenceChunk
    from cipm_msgs_py.fastcdr import reference_chunk_to_cdr
    from cipm_msgs_py.qos import qos_for

    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    node = rclpy.create_node("fake_sim")
    clock = node.create_publisher(Clock, names.CLOCK_TOPIC, qos_for(names.CLOCK_TOPIC))
    states = node.create_publisher(
        JointState, names.JOINT_STATES_TOPIC, qos_for(names.JOINT_STATES_TOPIC)
    )
    reference = node.create_publisher(
        MultiDOFJointTrajectory, names.GAIT_REFERENCE_TOPIC, qos_for(names.GAIT_REFERENCE_TOPIC)
    )
    if args.plan:  # standing still for the whole span: feet on the ground, COM at rest
        n = args.steps + 1
        at_rest = np.zeros((n, 4, 3))
        at_rest[:, 0, 2] = 0.2
        chunk = ReferenceChunk(0.0, np.arange(n) * args.dt, at_rest, np.zeros((n, 4, 3)),
                               np.zeros((n, 4, 3)))
        reference.publish(reference_chunk_to_cdr(chunk))

    def matched() -> bool:
        if clock.get_subscription_count() < args.clock_subscribers:
            return False
        return not args.wait_states or states.get_subscription_count() > 0

    while not matched() and not stop.wait(0.05):
        pass
    stop.wait(0.5)  # let the other subscribers (the runner's clock follower) match too
    velocity, effort = torques(np.arange(args.steps + 1), args.dt)
    position = np.zeros(12)
    for k in range(args.steps + 1):
        if stop.is_set():
            break
        t = k * args.dt
        clock.publish(convert.clock_msg(t))
        states.publish(convert.joint_state_to_msg(t, position, velocity[k], effort[k]))
    stop.wait()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
