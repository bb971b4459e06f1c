"""The in-process engine: the four substructure models composed in one process, no ROS (MODEL.md §9).

It is the fast path and the oracle that the distributed graph must match sample
for sample: each model is the very class a node wraps, values cross the model
boundaries through the same codec as the messages (`through_pose_codec`; the
wrench codec is the identity on doubles), and each step runs in the order of
§9: excitation → q_IP → q'_IP → F_m → F_m^NPC, then every state advances.
"""

from __future__ import annotations

import gc
from dataclasses import dataclass

from rths_common.divergence import describe, diverged
from rths_common.params import Parameters
from rths_common.planar import Pose2, Wrench2, through_pose_codec
from rths_exp.twin import ExperimentalTwin
from rths_npc.npc import PassivityController
from rths_num.disc import Disc
from rths_num.excitation import Excitation
from rths_transfer.actuator import TransferSystem

Row = tuple[Pose2, Pose2, Wrench2, Wrench2, Pose2, Pose2, tuple[float, float], tuple[float, float],
            Wrench2, tuple[float, float, float]]
"""One sample, as each publisher hands it to the codec: q_ip, q_ip_actual, f_measured, f_npc,
disc pose, beam pose, heel force, toe force, NPC damping, NPC power ratio (see `ROW_TOPICS`)."""

ROW_TOPICS = ('ip/command', 'ip/actual', 'wrench/measured', 'wrench/feedback', 'num/state', 'exp/state',
              'exp/contact/heel', 'exp/contact/toe', 'npc/damping', 'npc/power_ratio')
"""The topic each entry of a `Row` is published on."""


@dataclass(frozen=True)
class Divergence:
    """Where a run stopped because a state left the bound or became non-finite (MODEL.md §10)."""

    sample: int
    what: str


class Simulation:
    """A run of the loop, computed in batches of samples with `run`; `sample` is the next one."""

    def __init__(self, params: Parameters) -> None:
        self.params = params
        num, exp = params.num, params.exp
        self.dt = params.run.dt
        self.samples = params.run.steps + 1
        self.excitation = Excitation(params.excitation, num.x_0, num.y_0, num.phi_0, exp.y_0)
        self.disc = Disc(num, params.world.g)
        q_ip_0 = through_pose_codec(self.disc.interface_pose())
        self.transfer = TransferSystem(params.transfer, q_ip_0)
        self.npc = PassivityController(params.npc, self.dt)
        # the actuator starts at rest at q_IP(0) (lag state, or the ideal mode's first delayed
        # command), so its first output, decoded, is the pose the beam hangs from
        self.exp = ExperimentalTwin(exp, params.contact, params.world.g, self.dt, through_pose_codec(q_ip_0))
        self.sample = 0
        self.divergence: Divergence | None = None

    @property
    def done(self) -> bool:
        """All samples computed, or stopped by a divergence."""
        return self.divergence is not None or self.sample >= self.samples

    def run(self, count: int | None = None) -> list[Row]:
        """The next ``count`` samples (default: all that remain), fewer if the run diverges.

        The step creates no reference cycles, so the cycle collector is paused meanwhile: it
        would only walk the growing list of samples again and again (5 % of the time).
        """
        enabled = gc.isenabled()
        gc.disable()
        try:
            return self._run(count)
        finally:
            if enabled:
                gc.enable()

    def _run(self, count: int | None) -> list[Row]:
        stop = self.samples if count is None else min(self.sample + count, self.samples)
        dt = self.dt
        rows: list[Row] = []
        disc, exp, npc = self.disc, self.exp, self.npc
        beam, bound = exp.beam, self.params.run.state_bound
        # the blocks' methods, looked up once (a fifth of the step's cost is attribute lookups)
        excitation_at, interface_pose, disc_advance = self.excitation.at, disc.interface_pose, disc.advance
        command, output, transfer_advance = self.transfer.command, self.transfer.output, self.transfer.advance
        measure, exp_advance = exp.measure, exp.advance
        feedback, damping, ratios, npc_advance = npc.feedback, npc.damping, npc.ratios, npc.advance
        append, codec = rows.append, through_pose_codec
        for k in range(self.sample, stop):
            if diverged(disc, bound) or diverged(beam, bound):  # the run ends here, before sample k
                self.divergence = Divergence(k, f'{describe("disc", disc)}, {describe("beam", beam)}; '
                                                f'bound {bound} m or rad')
                break
            exc = excitation_at(k * dt)
            q_ip = interface_pose()
            q_ip_rx = codec(q_ip)
            command(q_ip_rx)
            q_actual = output()
            q_actual_rx = codec(q_actual)
            f_measured = measure(q_actual_rx)
            f_npc = feedback(f_measured)
            if k == 0:
                disc.set_preloads(exc, f_npc)
            append((q_ip, q_actual, f_measured, f_npc, (disc.x, disc.y, disc.phi), (beam.x, beam.y, beam.phi),
                    exp.f_heel, exp.f_toe, damping(), ratios()))
            disc_advance(exc, f_npc, dt)
            transfer_advance(dt)
            exp_advance(dt)
            npc_advance(q_ip_rx, q_actual_rx, f_measured, f_npc)
        self.sample += len(rows)
        return rows
