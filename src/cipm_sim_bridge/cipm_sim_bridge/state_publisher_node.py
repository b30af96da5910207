"""state_publisher_node: the robot's /tf and /tf_static, as robot_state_publisher gives them.

Subscribes:
    ``/joint_states`` (sensor_msgs/JointState, the contract's QoS): the 12 joint angles;
    ``/odom`` (nav_msgs/Odometry, frame ``odom``, child ``base_link``): the base pose.
Publishes:
    ``/tf`` (tf2_msgs/TFMessage; reliable, volatile, depth 100): one message per published
    /joint_states sample with a transform per movable URDF joint (parent link -> child link,
    stamped with the sample's stamp), and one per published /odom sample with
    ``odom -> base_link`` (stamped with the odometry's stamp);
    ``/tf_static`` (tf2_msgs/TFMessage; reliable, transient local, depth 1): the fixed URDF
    joints, once at start-up.
With ``publish_joint_transforms: false`` (a robot_state_publisher publishes the joints) only
``odom -> base_link`` goes out, and /joint_states is not subscribed.

Frame names are the URDF link names, so RViz or Foxglove with fixed frame ``odom`` show the
walking robot from these topics and ``/robot_description``. The transforms are
:class:`cipm_core.robot.transforms.RobotTransforms`: the URDF's joints through the library's
kinematics (the steps its forward kinematics chains), no second model of the robot.

Rate: ``publish_frequency`` (default 20 Hz, robot_state_publisher's) in sim time, on the
message stamps: of each stream the first sample of every period ``[k P, (k + 1) P)`` is
published (:class:`cipm_core.robot.transforms.StampDecimator`), so the rate does not depend on
how fast the simulation runs. Only the stamp of a /joint_states message is read (from its
serialized bytes) until one is due. It can change at run time.

Bad messages (missing or unknown joints, arrays of the wrong length, NaN, a quaternion that is
not of unit norm, other frame ids) are refused, counted per topic and logged (throttled); they
never crash the node, and the next good sample of the period is published instead.

``main()`` exits 0 on SIGINT, SIGTERM, KeyboardInterrupt and ExternalShutdownException.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from cipm_core.errors import CipmError, MessageError
from cipm_core.robot.description import load_robot_description
from cipm_core.robot.kinematics import RobotKinematics
from cipm_core.robot.transforms import (
    FrameTransform,
    RobotTransforms,
    StampDecimator,
    stamp_nanoseconds,
)
from cipm_msgs_py import convert, names
from cipm_msgs_py.fastcdr import stamp_from_cdr
from cipm_msgs_py.log_throttle import LogThrottle
from cipm_msgs_py.node_main import run_node
from cipm_msgs_py.params import declare_parameters_from_dataclass
from cipm_msgs_py.qos import qos_for

__all__ = ["StatePublisherNode", "StatePublisherSettings", "main"]


@dataclass(frozen=True)
class StatePublisherSettings:
    """Behaviour of the state publisher node.

    Attributes:
        publish_frequency: Rate of /tf in sim time, per stream (joint transforms from
            /joint_states, odom -> base_link from /odom), on the message stamps [Hz].
        publish_joint_transforms: Publish the URDF joints' transforms (/tf from
            /joint_states, /tf_static); false leaves them to a robot_state_publisher and
            publishes only odom -> base_link (read at start-up).
        urdf_path: URDF whose joints make the transform tree; empty for the project's own
            (read at start-up).
    """

    publish_frequency: float = field(default=20.0, metadata={"range": (0.1, 1000.0)})
    publish_joint_transforms: bool = True
    urdf_path: str = ""


def _transform_msg(transform: FrameTransform, sec: int, nanosec: int) -> TransformStamped:
    msg = TransformStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = transform.parent_frame
    msg.child_frame_id = transform.child_frame
    t = msg.transform.translation
    t.x, t.y, t.z = transform.translation
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = transform.rotation_xyzw
    return msg


class StatePublisherNode(Node):
    """/joint_states and /odom in, /tf and /tf_static out (see the module docstring).

    Args:
        context: rclpy context; the default one if None.
        parameter_overrides: Start-up parameter values (besides the command line's).

    Raises:
        ParameterError: If the start-up parameters are invalid or the URDF cannot be read.
    """

    def __init__(
        self,
        *,
        context: Context | None = None,
        parameter_overrides: list[Parameter] | None = None,
    ) -> None:
        super().__init__(
            names.STATE_PUBLISHER_NODE,
            context=context,
            parameter_overrides=parameter_overrides or [],
        )
        self._settings = declare_parameters_from_dataclass(
            self, "", StatePublisherSettings(),
            read_only=("urdf_path", "publish_joint_transforms"),
            on_change=self._on_settings,
        )
        settings = self._settings.value
        description = load_robot_description(settings.urdf_path or None)
        self._tree = RobotTransforms(RobotKinematics(description), names.ODOM_FRAME)
        self._joint_rate = StampDecimator(settings.publish_frequency)
        self._odom_rate = StampDecimator(settings.publish_frequency)
        self._published = {names.JOINT_STATES_TOPIC: 0, names.ODOM_TOPIC: 0}
        self._rejected = {names.JOINT_STATES_TOPIC: 0, names.ODOM_TOPIC: 0}
        # One logger and throttle key per input: a stream of bad joint states must not hide
        # the first bad odometry.
        self._throttle = LogThrottle()
        self._reject_loggers = {
            topic: self.get_logger().get_child(topic.strip("/")) for topic in self._rejected
        }

        self._tf_pub = self.create_publisher(TFMessage, names.TF_TOPIC, qos_for(names.TF_TOPIC))
        self.create_subscription(
            Odometry, names.ODOM_TOPIC, self._on_odom, qos_for(names.ODOM_TOPIC)
        )
        rate = f"{settings.publish_frequency:g} Hz of sim time"
        if not settings.publish_joint_transforms:
            self.get_logger().info(
                f"publishing {self._tree.odom_frame} -> {self._tree.base_frame} on"
                f" {names.TF_TOPIC} at {rate} (the joints are robot_state_publisher's)"
            )
            return
        self._static_pub = self.create_publisher(
            TFMessage, names.TF_STATIC_TOPIC, qos_for(names.TF_STATIC_TOPIC)
        )
        self._publish_static()
        # Raw: only the stamp is read until a sample is due (the bridge sends 500 a second).
        self.create_subscription(
            JointState, names.JOINT_STATES_TOPIC, self._on_joint_state,
            qos_for(names.JOINT_STATES_TOPIC), raw=True,
        )
        self.get_logger().info(
            f"publishing {len(self._tree.frames)} frames ({', '.join(self._tree.frames)}):"
            f" {len(self._tree.static_transforms)} on {names.TF_STATIC_TOPIC}, the rest on"
            f" {names.TF_TOPIC} at {rate}"
        )

    @property
    def settings(self) -> StatePublisherSettings:
        """The current settings."""
        return self._settings.value

    @property
    def transforms(self) -> RobotTransforms:
        """The transform tree."""
        return self._tree

    @property
    def published(self) -> dict[str, int]:
        """Samples published to /tf, per input topic."""
        return dict(self._published)

    @property
    def rejected(self) -> dict[str, int]:
        """Malformed samples refused, per input topic."""
        return dict(self._rejected)

    def _on_settings(self, settings: StatePublisherSettings) -> None:
        self._joint_rate.set_frequency(settings.publish_frequency)
        self._odom_rate.set_frequency(settings.publish_frequency)

    def _publish_static(self) -> None:
        stamp = self.get_clock().now().to_msg()
        self._static_pub.publish(
            TFMessage(
                transforms=[
                    _transform_msg(t, stamp.sec, stamp.nanosec)
                    for t in self._tree.static_transforms
                ]
            )
        )

    def _reject(self, topic: str, error: CipmError) -> None:
        self._rejected[topic] += 1
        if self._throttle.ready(topic, 1.0):
            self._reject_loggers[topic].warning(
                f"refused {topic} message #{self._rejected[topic]}: {error}"
            )

    def _on_joint_state(self, data: bytes) -> None:
        topic = names.JOINT_STATES_TOPIC
        try:
            sec, nanosec = stamp_from_cdr(data)
            stamp_ns = stamp_nanoseconds(sec, nanosec)
            if not self._joint_rate.due(stamp_ns):
                return
            sample = convert.joint_state_from_msg(deserialize_message(data, JointState))
            sample.require("position")
            transforms = self._tree.joint_transforms(sample.position)
        except CipmError as error:
            self._reject(topic, error)
            return
        self._joint_rate.take(stamp_ns)
        self._tf_pub.publish(
            TFMessage(transforms=[_transform_msg(t, sec, nanosec) for t in transforms])
        )
        self._published[topic] += 1

    def _on_odom(self, msg: Odometry) -> None:
        topic = names.ODOM_TOPIC
        sec, nanosec = msg.header.stamp.sec, msg.header.stamp.nanosec
        stamp_ns = stamp_nanoseconds(sec, nanosec)
        if not self._odom_rate.due(stamp_ns):
            return
        try:
            frames = (msg.header.frame_id, msg.child_frame_id)
            expected = (self._tree.odom_frame, self._tree.base_frame)
            if frames != expected:
                raise MessageError(
                    f"odometry of {frames[1]!r} in {frames[0]!r}; expected {expected[1]!r} in"
                    f" {expected[0]!r}"
                )
            p, o = msg.pose.pose.position, msg.pose.pose.orientation
            transform = self._tree.base_transform([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])
        except CipmError as error:
            self._reject(topic, error)
            return
        self._odom_rate.take(stamp_ns)
        self._tf_pub.publish(TFMessage(transforms=[_transform_msg(transform, sec, nanosec)]))
        self._published[topic] += 1


def main(args: list[str] | None = None) -> int:
    """Run the state publisher until SIGINT/SIGTERM; exit 0.

    Args:
        args: Command-line arguments (ROS arguments such as ``--ros-args -p ...``).

    Returns:
        0 on a clean shutdown.
    """
    return run_node(StatePublisherNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
