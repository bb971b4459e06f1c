"""npc_node: normalised passivity control between the measured and the fed-back interface wrench.

Started by hand: ros2 run rths_npc npc_node --ros-args --params-file config/paper.yaml --params-file ...
"""

from __future__ import annotations

import sys

from rths_common.ros import LockstepNode, run_node
from rths_common.topics import IP_ACTUAL, IP_COMMAND, NPC_DAMPING, NPC_RATIO, WRENCH_FEEDBACK, WRENCH_MEASURED
from rths_npc.npc import PassivityController


class NpcNode(LockstepNode):
    """Per sample k: F_m(t_k) in, F_m^NPC(t_k) out at once; then q_IP(t_k) and q'_IP(t_k) advance the filters."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('npc_node', [WRENCH_MEASURED, IP_COMMAND, IP_ACTUAL],
                         [WRENCH_FEEDBACK, NPC_DAMPING, NPC_RATIO], args)

    def run(self) -> None:
        """F_m^NPC(t_k) needs only F_m(t_k) and the filter states: it goes out before the poses are read."""
        self.wait_for_readers()
        npc, last = PassivityController(self.params.npc, self.params.run.dt), self.samples - 1
        for k in range(self.samples):
            f_measured = self.receive_wrench(WRENCH_MEASURED.name, k)
            f_npc = npc.feedback(f_measured)
            self.publish_wrench(WRENCH_FEEDBACK.name, k, f_npc)
            self.publish_wrench(NPC_DAMPING.name, k, npc.damping())
            self.publish(NPC_RATIO.name, k, npc.ratios())
            if k == last:
                break
            npc.advance(self.receive_pose(IP_COMMAND.name, k), self.receive_pose(IP_ACTUAL.name, k),
                        f_measured, f_npc)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``npc_node``."""
    sys.exit(run_node('npc_node', NpcNode, args))


if __name__ == '__main__':
    main()
