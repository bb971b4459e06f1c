"""exp_node: the experimental twin, the prosthesis on its load cell: couplings, beam, ground contact.

Started by hand: ros2 run rths_exp exp_node --ros-args --params-file config/paper.yaml --params-file ...
"""

from __future__ import annotations

import sys

from rths_common.divergence import describe, diverged
from rths_common.ros import LockstepError, LockstepNode, run_node
from rths_common.topics import CONTACT_HEEL, CONTACT_TOE, EXP_STATE, IP_ACTUAL, WRENCH_MEASURED
from rths_exp.twin import ExperimentalTwin


class ExpNode(LockstepNode):
    """Per sample k: q'_IP(t_k) in; F_m(t_k), the beam's pose and the heel and toe forces out; the beam steps."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('exp_node', [IP_ACTUAL],
                         [WRENCH_MEASURED, EXP_STATE, CONTACT_HEEL, CONTACT_TOE], args)

    def run(self) -> None:
        """The beam starts in equilibrium under the first executed pose."""
        self.wait_for_readers()
        p = self.params
        q_actual_0 = self.receive_pose(IP_ACTUAL.name, 0)
        twin = ExperimentalTwin(p.exp, p.contact, p.world.g, p.run.dt, q_actual_0)
        self.report['beam_equilibrium'] = dict(zip(('x', 'y', 'phi'), twin.initial_pose, strict=True))
        beam, bound, dt = twin.beam, p.run.state_bound, p.run.dt
        for k in range(self.samples):
            q_actual = q_actual_0 if k == 0 else self.receive_pose(IP_ACTUAL.name, k)
            if diverged(beam, bound):
                raise LockstepError('diverged', f'{self.name}: diverged at sample {k} (t = {k * dt:.4f} s): '
                                    f'{describe("beam", beam)}; bound {bound} m or rad', sample=k)
            self.publish_wrench(WRENCH_MEASURED.name, k, twin.measure(q_actual))  # the critical path first
            self.publish_pose(EXP_STATE.name, k, beam.pose())
            heel, toe = twin.f_heel, twin.f_toe
            self.publish_wrench(CONTACT_HEEL.name, k, (heel[0], heel[1], 0.0))
            self.publish_wrench(CONTACT_TOE.name, k, (toe[0], toe[1], 0.0))
            twin.advance(dt)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``exp_node``."""
    sys.exit(run_node('exp_node', ExpNode, args))


if __name__ == '__main__':
    main()
