"""num_node: the disc, its excitation and the lock-step master (publishes /clock).

Started by hand: ros2 run rths_num num_node --ros-args --params-file config/paper.yaml \
    --params-file config/scenarios/npc.yaml
"""

from __future__ import annotations

import sys

from rths_common.divergence import describe, diverged, pose_within
from rths_common.ros import LockstepError, LockstepNode, run_node
from rths_common.topics import CLOCK_TOPIC, IP_COMMAND, NUM_STATE, WRENCH_FEEDBACK
from rths_num.disc import Disc
from rths_num.excitation import Excitation


class NumNode(LockstepNode):
    """Per sample k: /clock and the disc's pose; then q_IP(t_{k+1}) on ip/command, F_m^NPC(t_k) in, and the disc steps.

    Explicit Euler moves the disc's pose with its rates alone (MODEL.md §9), so q_IP(t_{k+1})
    is out before the feedback of t_k arrives: the loop has one more sample in flight.
    """

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('num_node', [WRENCH_FEEDBACK], [IP_COMMAND, CLOCK_TOPIC, NUM_STATE], args)
        p = self.params
        self.disc = Disc(p.num, p.world.g)
        self.excitation = Excitation(p.excitation, p.num.x_0, p.num.y_0, p.num.phi_0, p.exp.y_0)

    def run(self) -> None:
        """The master's loop; every other node follows its stamps."""
        self.wait_for_readers()
        disc, excitation, dt = self.disc, self.excitation, self.params.run.dt
        bound, last = self.params.run.state_bound, self.samples - 1
        for k in range(self.samples):
            if diverged(disc, bound):
                raise LockstepError('diverged', f'{self.name}: diverged at sample {k} (t = {k * dt:.4f} s): '
                                    f'{describe("disc", disc)}; bound {bound} m or rad', sample=k)
            exc = excitation.at(k * dt)
            if k == 0:
                self.publish_pose(IP_COMMAND.name, k, disc.interface_pose())
            self.publish_clock(k)
            self.publish_pose(NUM_STATE.name, k, disc.pose())
            if k == last:
                break
            ahead = disc.next_pose(dt)
            if pose_within(ahead, bound):  # if not, the check of sample k + 1 ends the run
                self.publish_pose(IP_COMMAND.name, k + 1, disc.interface_pose_at(ahead))  # the critical path first
            f_npc = self.receive_wrench(WRENCH_FEEDBACK.name, k)
            if k == 0:
                self.report['preloads'] = dict(zip(('f_0x', 'f_0y', 'm_0'), disc.set_preloads(exc, f_npc),
                                                   strict=True))
            disc.advance(exc, f_npc, dt)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``num_node``."""
    sys.exit(run_node('num_node', NumNode, args))


if __name__ == '__main__':
    main()
