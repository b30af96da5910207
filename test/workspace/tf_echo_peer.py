"""A second process for test_tf2_msgs (not a test module): TFMessage over Fast DDS.

``publish``: publishes a fixed two-transform TFMessage on /tf_test every 50 ms until SIGINT.
``echo``: subscribes to /tf_test and writes the first message's frames and translations as
one JSON line to stdout, then exits 0.
"""

from __future__ import annotations

import json
import signal
import sys
import threading


def main() -> int:
    mode = sys.argv[1]
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from rclpy.signals import SignalHandlerOptions
    from tf2_msgs.msg import TFMessage

    rclpy.init(args=sys.argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    node = rclpy.create_node(f"tf_echo_peer_{mode}")
    if mode == "publish":
        pub = node.create_publisher(TFMessage, "/tf_test", 10)
        msg = TFMessage()
        for parent, child, x in (("odom", "base_link", 1.5), ("base_link", "torso", 0.25)):
            t = TransformStamped(child_frame_id=child)
            t.header.frame_id = parent
            t.transform.translation.x = x
            t.transform.rotation.w = 1.0
            msg.transforms.append(t)
        while not stop.is_set():
            pub.publish(msg)
            stop.wait(0.05)
    else:
        got: list[TFMessage] = []
        node.create_subscription(TFMessage, "/tf_test", got.append, 10)
        while not got and not stop.is_set():
            rclpy.spin_once(node, timeout_sec=0.05)
        if got:
            rows = [
                [t.header.frame_id, t.child_frame_id, t.transform.translation.x]
                for t in got[0].transforms
            ]
            print(json.dumps(rows), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
