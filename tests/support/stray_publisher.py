"""A node started by mistake: it publishes ip/command on the loop's domain, with the loop's QoS, made-up poses.

    python stray_publisher.py COUNT
    python stray_publisher.py --hold   (there before the run: publishes nothing, ends when its stdin closes)
"""

from __future__ import annotations

import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped

from rths_common.ros import LOOP_QOS, prepare_environment

prepare_environment()
rclpy.init()
node = rclpy.create_node('stray_num_node', namespace='/rths')
publisher = node.create_publisher(PoseStamped, 'ip/command', LOOP_QOS)
if sys.argv[1] == '--hold':
    print('up', flush=True)
    sys.stdin.read()  # ended cleanly (its shared-memory files removed) when the test closes the pipe
    node.destroy_node()
    rclpy.shutdown()
    sys.exit(0)
deadline = time.monotonic() + 10
while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:  # transfer_node, npc_node (no recorder)
    time.sleep(0.01)
print('matched', publisher.get_subscription_count(), flush=True)
for j in range(int(sys.argv[1])):
    message = PoseStamped()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(j * 100_000, 1_000_000_000)
    message.header.frame_id = 'world'
    message.pose.position.x, message.pose.orientation.w = 0.5, 1.0  # half a metre off: harmful if used
    publisher.publish(message)
    time.sleep(0.005)  # some 2 s: every reader discovers it meanwhile
publisher.wait_for_all_acked()
node.destroy_node()
rclpy.shutdown()
