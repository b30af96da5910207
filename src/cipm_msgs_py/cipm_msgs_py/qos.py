"""QoS profiles of the cipm topics: one profile per topic, used by publisher and subscriber.

| profile | reliability | durability | history | used for |
|---|---|---|---|---|
| ``CLOCK_QOS`` | reliable | volatile | keep last 10 | ``/clock`` (publisher side) |
| ``JOINT_STATES_QOS`` | reliable | volatile | keep last 5000 | ``/joint_states`` |
| ``CLOCK_QOS`` | reliable | volatile | keep last 10 | ``/diagnostics`` |
| ``LATCHED_QOS`` | reliable | transient local | keep last 1 | ``/robot_description``, |
|  |  |  |  | ``/gait/support_phase``, ``/gait/footsteps``, ``/gait/footstep_plan``, |
|  |  |  |  | ``/energy/totals`` (the final totals stay readable after the walk), |
|  |  |  |  | ``/gait/walk_end`` |
| ``CHUNK_QOS`` | reliable | transient local | keep last 64 | ``/gait/reference``, |
|  |  |  |  | ``/joint_commands`` |
| ``STATE_QOS`` | reliable | volatile | keep last 1000 | ``/odom``, COM/ZMP points, |
|  |  |  |  | ``/cmd_vel``, ``/gait/reference_rejections`` |
| ``TF_QOS`` | reliable | volatile | keep last 100 | ``/tf`` |
| ``TF_STATIC_QOS`` | reliable | transient local | keep last 1 | ``/tf_static`` |

Why these choices:

* ``/clock`` is published reliable so that both rclpy's own best-effort time-source
  subscription and reliable subscribers (``ros2 topic echo``) connect.
* ``/joint_states`` is reliable with a deep queue (10 s at the 2 ms physics step) because the
  energy monitor must see every sample; the default ``ros2 topic echo`` / robot_state_publisher
  QoS (reliable, depth 10) is compatible with it.
* Reference and command chunks are published ahead of time, possibly before a subscriber has
  matched; transient local with a deep history hands a late joiner the chunks already sent.
  Their readers keep all (``CHUNK_READER_QOS``, :func:`reader_qos_for`): a reader never
  overwrites a chunk it has not taken, so a flood of other messages on the topic can delay a
  good chunk but not push it out (history is not a matching policy: any writer matches).
* Every input topic also takes volatile publishers (``ros2 topic pub``, rclpy's default
  profile): :func:`cipm_msgs_py.subscriptions.subscribe_input` adds a volatile twin to a
  transient-local reader.
* Streams sampled with the physics (``/odom``, measured and reference COM/ZMP) keep 1000
  samples (2 s at 2 ms) so that a recorder that stalls for a moment loses none of them; a
  reliable keep-last writer overwrites what a slow reader has not taken yet.
* State that is published on change only (support phase, footstep plan, the URDF) is latched.
* ``/tf`` and ``/tf_static`` use tf2_ros' own profiles (``DynamicBroadcasterQoS``,
  ``StaticBroadcasterQoS``), which RViz, Foxglove and every tf2 listener expect.
"""

from __future__ import annotations

from typing import Final

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cipm_msgs_py import names

JOINT_STATES_DEPTH: Final[int] = 5000  # samples; 10 s at a 2 ms physics step
CHUNK_DEPTH: Final[int] = 64  # chunks (one per walking step)

CLOCK_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
JOINT_STATES_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=JOINT_STATES_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
LATCHED_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
CHUNK_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=CHUNK_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
CHUNK_READER_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_ALL,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
STATE_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
TF_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
TF_STATIC_QOS: Final[QoSProfile] = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# Topic -> the profile its publisher and subscribers use (names.TOPIC_TYPES and
# names.OPTIONAL_TOPIC_TYPES).
TOPIC_QOS: Final[dict[str, QoSProfile]] = {
    names.CLOCK_TOPIC: CLOCK_QOS,
    names.ROBOT_DESCRIPTION_TOPIC: LATCHED_QOS,
    names.JOINT_STATES_TOPIC: JOINT_STATES_QOS,
    names.ODOM_TOPIC: STATE_QOS,
    names.COM_MEASURED_TOPIC: STATE_QOS,
    names.ZMP_MEASURED_TOPIC: STATE_QOS,
    names.IMU_TOPIC: JOINT_STATES_QOS,  # every physics step, like /joint_states
    names.GAIT_REFERENCE_TOPIC: CHUNK_QOS,
    names.COM_REFERENCE_TOPIC: STATE_QOS,
    names.ZMP_REFERENCE_TOPIC: STATE_QOS,
    names.SUPPORT_PHASE_TOPIC: LATCHED_QOS,
    names.FOOTSTEPS_TOPIC: LATCHED_QOS,
    names.FOOTSTEP_PLAN_TOPIC: LATCHED_QOS,
    names.CMD_VEL_TOPIC: STATE_QOS,
    names.JOINT_COMMANDS_TOPIC: CHUNK_QOS,
    names.ENERGY_TOTALS_TOPIC: LATCHED_QOS,  # the final totals stay readable after a walk
    names.REFERENCE_REJECTIONS_TOPIC: STATE_QOS,  # every rejection reaches the planner
    names.DIAGNOSTICS_TOPIC: CLOCK_QOS,  # reliable, volatile, depth 10 (what the tools expect)
    names.TF_TOPIC: TF_QOS,
    names.TF_STATIC_TOPIC: TF_STATIC_QOS,
    names.FEEDBACK_STAMP_TOPIC: STATE_QOS,
    names.WALK_END_TOPIC: LATCHED_QOS,  # a bridge that joins late learns that the walk ended
}


# Topic -> the profile its subscribers use where it differs from the publishers' one.
READER_QOS: Final[dict[str, QoSProfile]] = {
    names.GAIT_REFERENCE_TOPIC: CHUNK_READER_QOS,
    names.JOINT_COMMANDS_TOPIC: CHUNK_READER_QOS,
}


def reader_qos_for(topic: str) -> QoSProfile:
    """Return the profile the suite's subscribers of a cipm topic use.

    Args:
        topic: Absolute topic name (see :func:`qos_for`).

    Returns:
        The reader profile: keep-all for the chunk topics, else the topic's profile.

    Raises:
        KeyError: If the topic is not a cipm topic.
    """
    return READER_QOS.get(topic) or qos_for(topic)


def qos_for(topic: str) -> QoSProfile:
    """Return the QoS profile of a cipm topic.

    Args:
        topic: Absolute topic name, one of the ``*_TOPIC`` constants in
            :mod:`cipm_msgs_py.names`.

    Returns:
        The profile both its publisher and its subscribers use.

    Raises:
        KeyError: If the topic is not a cipm topic.
    """
    try:
        return TOPIC_QOS[topic]
    except KeyError:
        raise KeyError(f"{topic!r} is not a cipm topic; known: {sorted(TOPIC_QOS)}") from None
