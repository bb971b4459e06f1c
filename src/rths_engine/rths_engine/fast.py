"""The fast engine: the loop of docs/MODEL.md §3–§9 and the exchange period of §12, compiled with numba.

It is the scalar engine's loop (`rths_engine.engine.Simulation`) over the very functions the
blocks call: `rths_engine.kernel` holds the states and the order, `rths_engine.compiled` compiles
the physics modules' functions into it, and this module gives it each model's constants and
initial state, computed by the same functions as the blocks' (the beam's start is
`rths_exp.equilibrium.static_equilibrium`). A run equals the scalar engine's bit for bit. This
is the Cartesian loop alone (the virtual chain's supervisor, ``safety.chain``, is not part of it:
it equals the scalar engine run with ``safety.enabled=false``, and a run ends only by diverging,
docs/MODEL.md §10). The rig's loop (``run.rig=stewart``: the Stewart driver, the virtual rig's
kinematics and leg servos, and the supervisor when ``safety.enabled``) is `rths_engine.fast_rig`'s
`simulate_rig`, over `rths_engine.kernel_rig`; `rths_engine.fast_rig.simulate_loop` runs either loop as
the parameters say (sweeps run through it), and `simulate` refuses a rig's run.

Compiled rather than vectorised over runs, by measurement on the bench's 2-core machine: one
compiled 4 s run takes ~10 ms, while a numpy step over a batch of runs costs ~150 array
operations whatever the batch, so numpy needs batches of thousands of runs to come near
(docs/ANALYSIS.md, "Many runs: the fast engine").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import numpy.typing as npt
from numba.core.dispatcher import Dispatcher

from rths_common.params import Parameters
from rths_common.planar import BodyState, through_pose_codec
from rths_comp.compensator import constants_of as compensation_constants
from rths_comp.ilc import load_correction
from rths_engine.compiled import compiled
from rths_engine.errors import FastEngineError
from rths_engine.kernel import ModelConstants, RunConstants, Start, run_kernel
from rths_exp.equilibrium import static_equilibrium
from rths_exp.twin import specimen_constants
from rths_npc.npc import npc_channel_constants
from rths_num.disc import disc_constants
from rths_num.excitation import excitation_constants
from rths_num.interface import interface_pose
from rths_transfer.actuator import lag_constants

Array = npt.NDArray[np.float64]

RECORD = ('q_ip_x', 'q_ip_y', 'q_ip_phi', 'q_ip_actual_x', 'q_ip_actual_y', 'q_ip_actual_phi',
          'f_measured_x', 'f_measured_y', 'm_measured_z', 'f_npc_x', 'f_npc_y', 'm_npc_z',
          'x_num', 'y_num', 'phi_num', 'x_exp', 'y_exp', 'phi_exp',
          'f_heel_x', 'f_heel_y', 'f_toe_x', 'f_toe_y', 'f_d_x', 'f_d_y', 'm_d_z',
          'ratio_x', 'ratio_y', 'ratio_phi')
"""One recorded row per exchange instant t_j (every sample when N = 1), as the scalar engine's rows."""
COMPENSATED = ('c_x', 'c_y', 'c_phi')
"""The compensated command (docs/MODEL.md §14, ip/compensated), recorded after `RECORD` in a compensated run."""
COLUMNS = len(RECORD) + len(COMPENSATED)


@cache
def kernel() -> Dispatcher:
    """`run_kernel` compiled, its physics functions in it; on disk under the digest of all of them."""
    return compiled(run_kernel, cache=True)


def constants(params: Parameters) -> tuple[RunConstants, ModelConstants]:
    """The run's and each model's constants, from the physics modules' own ``*_constants``."""
    r, num, exp, tr, npc = params.run, params.num, params.exp, params.transfer, params.npc
    t_x, signed = r.dt_exchange, npc.normalization == 'signed'
    run: RunConstants = (r.dt, t_x, r.state_bound, r.exchange_every, r.steps,
                         (tr.delay[0], tr.delay[1], tr.delay[2]), tr.mode == 'lag', npc.enabled,
                         params.compensation.method != 'none')
    lags = tuple(lag_constants(f, z) for f, z in zip(tr.f_n, tr.zeta, strict=True))
    channels = tuple(npc_channel_constants(g, t, s, t_x, signed, npc.epsilon)
                     for g, t, s in zip(npc.g_p, npc.t_lp, npc.t_d, strict=True))
    model = (excitation_constants(params.excitation, num.x_0, num.y_0, num.phi_0, exp.y_0),
             disc_constants(num, params.world.g), specimen_constants(exp, params.contact, params.world.g),
             lags, channels, compensation_constants(params))
    return run, model  # type: ignore[return-value]  # the tuples of three, by construction


def start(params: Parameters) -> Start:
    """The disc at rest, the beam in its static equilibrium under the first executed pose, q_IP(0) decoded.

    As the blocks start: the actuator at rest at the decoded q_IP(0), whose first output the twin
    decodes again and hangs the beam from (`static_equilibrium`, docs/MODEL.md §3, §6).
    """
    num = params.num
    disc: BodyState = (num.x_0, num.y_0, num.phi_0, 0.0, 0.0, 0.0)
    q_ip_0 = through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r))
    x, y, phi = static_equilibrium(through_pose_codec(q_ip_0), params.exp, params.world.g)
    return disc, (x, y, phi, 0.0, 0.0, 0.0), q_ip_0


def beam_start(params: Parameters) -> Array:
    """The beam's initial pose (x_E, y_E, φ_E) of a run."""
    return np.array(start(params)[1][:3], dtype=np.float64)


@dataclass(frozen=True)
class FastRun:
    """A run's signals at the exchange instants (one row of `signals` per `RECORD` name), where it diverged."""

    signals: Array
    """Shape (len(names), exchanges): each signal contiguous, as the measures read them."""
    divergence: int | None
    """The first sample whose state is beyond the bound (the run stopped before it), or None."""
    exchange_every: int
    dt: float
    names: tuple[str, ...] = RECORD
    """The signal of each row: `RECORD`, and `COMPENSATED` after it in a compensated run."""
    stopped: str | None = None
    """On the rig: the supervisor's hold or abort, or a refusal, in words (the run's last rows are before it)."""

    @property
    def diverged(self) -> bool:
        """Stopped by a divergence (docs/MODEL.md §10)."""
        return self.divergence is not None

    @property
    def rows(self) -> Array:
        """One row per exchange instant, one column per `RECORD` name (as the scalar engine's rows)."""
        rows: Array = self.signals.T
        return rows

    def column(self, name: str) -> Array:
        """One recorded signal by its name (`names`)."""
        signal: Array = self.signals[self.names.index(name)]
        return signal

    def block(self, first: str) -> Array:
        """Three consecutive signals from ``first`` (a pose or wrench), shape (exchanges, 3)."""
        i = self.names.index(first)
        block: Array = self.signals[i:i + 3].T
        return block


def feedforward_of(params: Parameters) -> Array:
    """ILC's correction u(j) per exchange (`compensation.ilc.correction`), one row of zeros for another method."""
    c = params.compensation
    if c.method != 'ilc':
        return np.array([[0.0, 0.0, 0.0]], dtype=np.float64)
    return np.array(load_correction(c.ilc_correction, params.run.exchanges), dtype=np.float64)


def simulate(params: Parameters) -> FastRun:
    """One run of the Cartesian loop with the fast engine (a rig's: `rths_engine.fast_rig.simulate_loop`)."""
    if params.run.rig != 'none':
        raise FastEngineError(f'run.rig = {params.run.rig!r}: the Cartesian loop would stand in for the rig\'s; '
                              'rths_engine.fast_rig.simulate_loop runs either')
    run, model = constants(params)
    first = start(params)
    held = np.empty((max(params.transfer.delay) + 1, 3), dtype=np.float64)
    held[:] = first[2]  # the delay line gives q_IP(0) until the first command is n samples old
    signals = np.empty((COLUMNS, params.run.exchanges), dtype=np.float64)
    written, divergence = kernel()(run, model, first, signals, held, feedforward_of(params))
    names = RECORD + COMPENSATED if params.compensation.method != 'none' else RECORD
    return FastRun(np.ascontiguousarray(signals[:len(names), :written]), None if divergence < 0 else int(divergence),
                   params.run.exchange_every, params.run.dt, names)
