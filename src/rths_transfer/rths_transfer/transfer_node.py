"""transfer_node: the actuator twin between the commanded and the executed interface motion.

A real Stewart-platform driver replaces this node by subscribing ip/command and
publishing ip/actual with the same types and stamps.

Started by hand: ros2 run rths_transfer transfer_node --ros-args --params-file config/paper.yaml --params-file ...
"""

from __future__ import annotations

import sys

from rths_common.planar import Pose2
from rths_common.ros import LockstepNode, run_node
from rths_common.topics import IP_ACTUAL, IP_COMMAND
from rths_transfer.actuator import TransferSystem


class TransferNode(LockstepNode):
    """Per sample k: q'_IP(t_k) on ip/actual; in lag mode two samples ahead of the commands it has.

    The lag is strictly proper and integrated by explicit Euler (MODEL.md §7, §9): q'_IP(t_{k+1})
    follows from the state at t_k alone, which the commands up to t_{k−1} set, so it goes out
    before q_IP(t_k) arrives. The ideal mode passes each command through as it comes.
    """

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('transfer_node', [IP_COMMAND], [IP_ACTUAL], args)

    def run(self) -> None:
        """Start at rest at the first command, then follow the commands."""
        self.wait_for_readers()
        q_ip_0 = self.receive_pose(IP_COMMAND.name, 0)
        transfer = TransferSystem(self.params.transfer, q_ip_0)
        dt, last = self.params.run.dt, self.samples - 1

        def command(k: int) -> Pose2:
            return q_ip_0 if k == 0 else self.receive_pose(IP_COMMAND.name, k)

        if not transfer.strictly_proper:
            for k in range(self.samples):
                transfer.command(command(k))
                self.publish_pose(IP_ACTUAL.name, k, transfer.output())
                transfer.advance(dt)
            return
        self.publish_pose(IP_ACTUAL.name, 0, transfer.output())
        for k in range(last):
            self.publish_pose(IP_ACTUAL.name, k + 1, transfer.next_output(dt))
            transfer.command(command(k))
            transfer.advance(dt)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``transfer_node``."""
    sys.exit(run_node('transfer_node', TransferNode, args))


if __name__ == '__main__':
    main()
