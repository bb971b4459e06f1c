"""The parameter schema: one frozen dataclass per section, one field per parameter with its unit and rule.

Every model, node and tool reads the same `Parameters`. The schema is the dataclasses below,
so the documentation, the validation (`rths_common.validation`) and the typed access cannot
drift apart; parameter files and command-line overrides are `rths_common.paramfiles`
(`with_overrides`: a copy with overrides). Both import this module, never the other way.
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from dataclasses import dataclass
from typing import Any, Literal

from rths_common.errors import ParameterError
from rths_common.fields import DOFS, NS_PER_S, IntTriple, Rule, Triple, _p, key_of
from rths_common.params_compensation import CompensationParams

__all__ = ['DOFS', 'NS_PER_S', 'CompensationParams', 'IntTriple', 'Parameters', 'Rule', 'Triple', 'key_of']


@dataclass(frozen=True)
class RunParams:
    """Time stepping (docs/MODEL.md §9) and the divergence bound (§10)."""

    dt: float = _p('s', 'step ΔT of the forward-Euler integration', 'positive')
    t_stop: float = _p('s', 'simulated duration; samples are t_k = k·ΔT, k = 0..t_stop/ΔT', 'positive')
    state_bound: float = _p(
        'm, rad', 'a run diverges when a pose coordinate of the disc or beam exceeds this', 'positive'
    )
    rig: Literal['none', 'stewart'] = _p('', "'none': the actuator twin and the experimental twin as two nodes; "
                                         "'stewart': the Stewart-platform driver stands for both (docs/MODEL.md §13)")
    exchange_every: int = _p('samples', 'N: the loop exchanges every N samples, T_x = N·ΔT; every model still '
                             'integrates at ΔT in between (docs/MODEL.md §12); N must divide t_stop/ΔT', 'positive')

    @property
    def dt_ns(self) -> int:
        """ΔT in integer nanoseconds: the stamp increment."""
        return round(self.dt * NS_PER_S)

    @property
    def steps(self) -> int:
        """Number of steps; there is one more sample than steps."""
        return round(self.t_stop / self.dt)

    @property
    def exchanges(self) -> int:
        """Number of exchanges, t_j = j·T_x for j = 0..steps/N: one message per loop topic each."""
        return self.steps // self.exchange_every + 1

    @property
    def dt_exchange(self) -> float:
        """T_x = N·ΔT (s): the exchange period."""
        return self.exchange_every * self.dt

    @property
    def exchange_ns(self) -> int:
        """T_x in integer nanoseconds: the stamp increment of the loop topics."""
        return self.exchange_every * self.dt_ns


@dataclass(frozen=True)
class WorldParams:
    """Environment."""

    g: float = _p('m/s²', 'gravitational acceleration, acting along −y', 'positive')


@dataclass(frozen=True)
class ExcitationParams:
    """Excitation trajectories of the disc (docs/MODEL.md §6)."""

    a_x: float = _p('m', 'amplitude A_x of the horizontal excitation')
    a_y: float = _p('m', 'amplitude A_y of the vertical excitation')
    a_phi: float = _p('rad', 'amplitude A_φ of the rotational excitation')
    f_d: float = _p('Hz', 'excitation frequency f_d (x and φ run at f_d/2)', 'positive')


@dataclass(frozen=True)
class NumParams:
    """The disc, the numerical substructure (docs/MODEL.md §2, §6)."""

    m: float = _p('kg', 'disc mass m_NUM', 'positive')
    r: float = _p('m', 'disc radius r_NUM; the interface point is on the rim', 'positive')
    x_0: float = _p('m', 'initial centre x_NUM,0')
    y_0: float = _p('m', 'initial centre y_NUM,0')
    phi_0: float = _p('rad', 'initial angle φ_NUM,0')
    k_p: Triple = _p('N/m, N/m, N·m/rad', 'PD stiffness to the excitation, per DoF (x, y, φ)', 'non_negative')
    k_d: Triple = _p('N·s/m, N·s/m, N·m·s/rad', 'PD damping to the excitation, per DoF', 'non_negative')


@dataclass(frozen=True)
class ExpParams:
    """The beam (foot) and its couplings, the experimental substructure (docs/MODEL.md §2–§4)."""

    m: float = _p('kg', 'beam mass m_EXP', 'positive')
    l: float = _p('m', 'beam length l_EXP; the contact points are its ends', 'positive')
    a: float = _p('m', 'offset a of the beam interface point from the CoM along the beam')
    x_0: float = _p('m', "Table 5.1's CoM x (its typo corrected); for comparison, runs start at the solved equilibrium")
    y_0: float = _p('m', "Table 5.1's CoM y; also sets the vertical excitation amplitude (§6)")
    phi_0: float = _p('rad', "Table 5.1's beam angle; for comparison, runs start at the solved equilibrium")
    k_p_par: float = _p('N/m', 'stiffness along e_par', 'non_negative')
    k_d_par: float = _p('N·s/m', 'damping along e_par', 'non_negative')
    k_p_per: float = _p('N/m', 'stiffness along e_per', 'non_negative')
    k_d_per: float = _p('N·s/m', 'damping along e_per', 'non_negative')
    k_p_rot: float = _p('N·m/rad', 'rotational stiffness, undeformed at φ_E = φ_N', 'non_negative')
    k_d_rot: float = _p('N·m·s/rad', 'rotational damping', 'non_negative')
    l_0: float = _p('m', 'rest length of the parallel coupling', 'non_negative')


@dataclass(frozen=True)
class ContactParams:
    """Geyer–Herr ground contact per contact point (docs/MODEL.md §5)."""

    k_y: float = _p('N/m', 'vertical ground stiffness', 'positive')
    v_y_max: float = _p('m/s', 'vertical velocity where the ground force vanishes', 'positive')
    k_x: float = _p('N/m', 'horizontal stiffness while sticking', 'positive')
    v_x_max: float = _p('m/s', 'horizontal velocity scale of the sticking damping', 'positive')
    mu_sl: float = _p('1', 'sliding friction coefficient', 'non_negative')
    mu_st: float = _p('1', 'static friction coefficient', 'non_negative')
    v_lim: float = _p('m/s', 'speed below which a sliding point sticks', 'positive')


@dataclass(frozen=True)
class TransferParams:
    """The transfer system, here the actuator twin (docs/MODEL.md §7)."""

    mode: Literal['lag', 'ideal'] = _p('', "'lag': delay then second-order lag; 'ideal': q' = delayed q")
    f_n: Triple = _p('Hz', 'natural frequency of the lag, per DoF (x, y, φ)', 'positive')
    zeta: Triple = _p('1', 'damping ratio of the lag, per DoF', 'non_negative')
    delay: IntTriple = _p('samples', 'pure delay n before the lag, per DoF', 'non_negative')


@dataclass(frozen=True)
class NpcParams:
    """Normalised passivity control, per DoF (docs/MODEL.md §8)."""

    enabled: bool = _p('', 'with NPC disabled, F_m^NPC = F_m')
    normalization: Literal['absolute', 'signed'] = _p(
        '', "'absolute': P̃_tot = |P̃_EXP| + |P̃_NUM|; 'signed': the study's P̃_EXP + P̃_NUM"
    )
    epsilon: float = _p('W', 'F_d = 0 unless P̃_tot > ε', 'positive')
    g_p: Triple = _p('N·s/m, N·s/m, N·m·s/rad', 'gain G_p per DoF (x, y, φ)', 'non_negative')
    t_lp: Triple = _p('s', 'time constant T_LP of the power low-pass, per DoF', 'positive')
    t_d: Triple = _p('s', 'time constant of the damping-force smoothing, per DoF', 'positive')


@dataclass(frozen=True)
class StewartParams:
    """The Stewart platform: geometry, mount, leg servo, forward kinematics, sensor (docs/MODEL.md §13)."""

    r_b: float = _p('m', 'radius r_B of the base joints b_i, in the base plane Z = 0', 'positive')
    r_p: float = _p('m', 'radius r_P of the platform joints a_i, in the top plate', 'positive')
    alpha_b: float = _p('rad', 'α_B: angle between the two base joints of a pair (pairs 120° apart)', 'positive')
    alpha_p: float = _p('rad', 'α_P: angle between the two platform joints of a pair (pairs 60° from the base '
                        'pairs)', 'positive')
    h_0: float = _p('m', 'home height of the top plate above the base, level', 'positive')
    d_s: float = _p('m', 'the force-torque sensor frame S at (0, 0, d_S) above the top plate', 'finite')
    d_ip: float = _p('m', 'the interface point at (0, 0, d_IP) above the top plate', 'finite')
    stroke: float = _p('m', 'leg stroke ± about the home length', 'positive')
    v_leg_max: float = _p('m/s', 'leg speed limit', 'positive')
    f_leg_max: float = _p('N', 'leg force limit', 'positive')
    m_adaptor: float = _p('kg', 'adaptor mass between sensor and IP, its centre at the IP', 'non_negative')
    p_mount: Triple = _p('m', 'p_mount of T_BW = (R_X(π), p_mount): the world origin in the base frame (x, y, z)')
    phi_offset: float = _p('rad', 'planar angle at which the platform is level (the mount\'s angle offset)')
    servo: Literal['lag', 'cascade'] = _p('', "leg servo: 'lag' second-order lag of the leg length; "
                                          "'cascade' P-PI-PI on the leg plant")
    f_n: float = _p('Hz', 'natural frequency of the lag servo (every leg)', 'positive')
    zeta: float = _p('1', 'damping ratio of the lag servo (every leg)', 'non_negative')
    delay: int = _p('samples', "pure delay of the legs' setpoints before their servo (every leg; the controller's "
                    'transport delay), in the loop; the moves outside it are not delayed', 'non_negative')
    k_pos: float = _p('1/s', 'cascade: position P gain, leg speed command per metre of length error', 'positive')
    k_vel: float = _p('N·s/m', 'cascade: velocity PI, proportional gain (force per m/s)', 'non_negative')
    k_i_vel: float = _p('N/m', 'cascade: velocity PI, integral gain', 'non_negative')
    k_force: float = _p('1', 'cascade: force PI, proportional gain (drive command per newton of error)',
                        'non_negative')
    k_i_force: float = _p('1/s', 'cascade: force PI, integral gain', 'non_negative')
    m_leg: float = _p('kg', 'leg plant: moving mass of one leg', 'positive')
    c_leg: float = _p('N·s/m', 'leg plant: viscous friction', 'non_negative')
    tau_drive: float = _p('s', "leg plant: time constant of the drive's force", 'positive')
    f_drive_max: float = _p('N', "leg plant: saturation of the drive's force", 'positive')
    fk_tol: float = _p('m', 'forward kinematics converged when every |ΔL_i| is below this', 'positive')
    fk_iterations: int = _p('1', 'at most this many Newton–Raphson iterations of the forward kinematics',
                            'positive')
    cond_max: float = _p('1', "a pose whose Jacobian's condition number exceeds this is near-singular: a fault",
                         'positive')
    sensor_offset_force: Triple = _p('N', 'emulated sensor: constant force offset in S (x, y, z)')
    sensor_offset_torque: Triple = _p('N·m', 'emulated sensor: constant torque offset in S (x, y, z)')
    sensor_noise_force: float = _p('N', 'emulated sensor: standard deviation of the force noise', 'non_negative')
    sensor_noise_torque: float = _p('N·m', 'emulated sensor: standard deviation of the torque noise',
                                    'non_negative')
    sensor_quantum_force: float = _p('N', 'emulated sensor: force resolution (0: none)', 'non_negative')
    sensor_quantum_torque: float = _p('N·m', 'emulated sensor: torque resolution (0: none)', 'non_negative')
    sensor_seed: int = _p('1', "emulated sensor: the noise generator's seed", 'non_negative')
    reply_timeout: float = _p('s', "udp backend: a setpoint's reply later than this is a silent controller: a fault",
                              'positive')
    move_timeout: float = _p('s', "udp backend: a move's reply later than this is a silent controller: a fault",
                             'positive')
    lifecycle_timeout: float = _p('s', 'udp backend: the reply to a configure, activate, hold or deactivate later '
                                  'than this is a silent controller: a fault', 'positive')
    move_period: float = _p('s', "the period of the driver's moves outside the loop (ramps, settling): each move's "
                            'setpoints are held this long; a whole multiple of run.dt', 'positive')
    connect_timeout: float = _p('s', 'udp backend: how long the driver waits for a controller that is not listening '
                                'yet (each first request refused by the host is sent again until then)', 'positive')
    backend: str = _p('', "the rig driver's hardware: 'sim' (the rig's twin in process) or "
                      "'udp://HOST:PORT' (a controller speaking the rig protocol, e.g. rig_emulator)")


@dataclass(frozen=True)
class RosParams:
    """What only the distributed graph uses (docs/ARCHITECTURE.md); frame_id also goes into every bag."""

    frame_id: str = _p('', 'frame of every stamped message (world frame, docs/MODEL.md §1)')
    timeout: float = _p('s', "a node waiting longer than this for an input stops the run (after the loop's "
                        'first round)', 'positive')
    startup_timeout: float = _p('s', "time allowed for discovery and the loop's first round (the nodes start)",
                                'positive')
    wait_for_recorder: bool = _p('', 'publishers also wait for a recorder to match before the first sample')
    record_batch: int = _p('samples', 'record-only topics (/clock, states, contact forces, NPC diagnostics) are '
                           'published in batches of this many samples (1 publishes each at once); under the '
                           'launcher each node writes its journal every this many exchanges', 'positive')
    live_every: int = _p('exchanges', 'under the launcher the nodes journal every output (every sample goes into '
                         'the bag) and publish their record-only topics live only every this many exchanges, for '
                         'viewers', 'positive')
    pin_cpus: bool = _p('', 'with fewer CPUs than the loop has processes, the launcher keeps loop neighbours '
                        'on one CPU (rths_bringup.placement.cpu_placement); false leaves it to the scheduler')
    run_id: str = _p('', "names the run: each node says it in its handshake, and a node or recorder refuses peers "
                     "and samples of another run id; the launcher gives each run its own; '' (by hand): runs are "
                     'told apart by their parameters and their publishers only')
    idle_timeout: float = _p('s', 'the recorder ends (its bag written with what it has, exit 1) when no sample has '
                             'come for this long once every topic has had its first; above ros.timeout, so that '
                             'the nodes report a stop first', 'positive')

    def __post_init__(self) -> None:
        if not self.idle_timeout > self.timeout:
            raise ParameterError([f'ros.idle_timeout = {self.idle_timeout!r}: must exceed ros.timeout = '
                                  f'{self.timeout!r} (the nodes name a stop before the recorder gives up)'])



def _plain(values: list[float]) -> float | list[float]:
    """A one-entry list as its value, for messages."""
    return values[0] if len(values) == 1 else values

@dataclass(frozen=True)
class SafetyParams:
    """The safety supervisor's limits and ramps (docs/SAFETY.md, "The supervisor", "Ramps").

    Each limit has a hold bound (reached: hold, stop, ramp back) and a hard bound (abort: drives off);
    a value beyond ``warn_ratio`` of its hold bound warns. The legs' hard bounds are the rig's ratings
    (stewart.stroke, v_leg_max, f_leg_max), their hold bounds ``leg_ratio`` of those.
    """

    enabled: bool = _p('', 'false: no limit stops the run and no ramp is run (a virtual chain studying '
                       'divergence); the summary says the supervisor was off')
    chain: bool = _p('', "true: the virtual chain's transfer block runs the supervisor too (the rig's driver always "
                     'does when enabled); false by default: a virtual run that goes unstable is a finding '
                     '(docs/MODEL.md §10, §12), no hardware is at risk, and the engine keeps its speed')
    warn_ratio: float = _p('1', 'a value beyond this fraction of its hold bound warns (counted, logged)', 'positive')
    leg_ratio: float = _p('1', "the legs' hold bounds as a fraction of the rig's ratings (stewart.stroke, "
                          'v_leg_max, f_leg_max), which are their hard bounds', 'positive')
    workspace: Triple = _p('m, m, rad', "hold: the IP's distance from its start pose, per DoF (x, y, φ)", 'positive')
    workspace_hard: Triple = _p('m, m, rad', "abort: the IP's distance from its start pose, per DoF", 'positive')
    force: float = _p('N', 'hold: interface force |F| = √(F_x² + F_y²)', 'positive')
    force_hard: float = _p('N', 'abort: interface force |F|', 'positive')
    moment: float = _p('N·m', 'hold: interface moment |M_z|', 'positive')
    moment_hard: float = _p('N·m', 'abort: interface moment |M_z|', 'positive')
    data_age: float = _p('s', 'abort: sensor data older than this is stale (a fault)', 'positive')
    ramp_time: float = _p('s', 'duration of each ramp (home to the first command, back to home), quintic', 'positive')

    def __post_init__(self) -> None:
        pairs = (('workspace', list(self.workspace_hard), list(self.workspace)),
                 ('force', [self.force_hard], [self.force]), ('moment', [self.moment_hard], [self.moment]))
        problems = [f'safety.{name}_hard = {_plain(hard)!r}: must exceed safety.{name} = {_plain(hold)!r}'
                    + (' in every entry' if len(hard) > 1 else '')
                    for name, hard, hold in pairs if any(h <= s for h, s in zip(hard, hold, strict=True))]
        if not self.warn_ratio < 1:
            problems.append(f'safety.warn_ratio = {self.warn_ratio!r}: must be below 1 (a margin below the limit)')
        if not self.leg_ratio <= 1:
            problems.append(f'safety.leg_ratio = {self.leg_ratio!r}: must not exceed 1 (hold before the rating)')
        if problems:
            raise ParameterError(problems)


@dataclass(frozen=True)
class RealtimeParams:
    """Real-time mode: absolute deadlines t_0 + j·T_x, scheduling (docs/SAFETY.md, "Real-time mode")."""

    enabled: bool = _p('', 'true: the master releases exchange j no earlier than t_0 + j·T_x on the monotonic '
                       'clock; false: the loop runs as fast as it can')
    late_limit: int = _p('exchanges', 'this many consecutive late exchanges stop the run (supervisor: hold)',
                         'positive')
    policy: Literal['fifo', 'rr', 'batch', 'default'] = _p(
        '', "scheduling of the loop's processes: 'fifo' SCHED_FIFO, 'rr' SCHED_RR (real-time, where permitted, "
        "else a recorded fallback), 'batch' SCHED_BATCH, 'default' unchanged")
    priority: int = _p('1', 'real-time priority for fifo and rr, 1–99', 'positive')
    lock_memory: bool = _p('', 'mlockall(MCL_CURRENT | MCL_FUTURE): no page faults inside the loop')
    freeze_gc: bool = _p('', 'gc.freeze() and gc.disable() around the loop: no collection pauses inside it')

    def __post_init__(self) -> None:
        if not 1 <= self.priority <= 99:
            raise ParameterError([f'realtime.priority = {self.priority!r}: must be 1–99'])


@dataclass(frozen=True)
class Parameters:
    """Everything a run depends on; see config/paper.yaml for the study's values."""

    run: RunParams
    world: WorldParams
    excitation: ExcitationParams
    num: NumParams
    exp: ExpParams
    contact: ContactParams
    transfer: TransferParams
    npc: NpcParams
    compensation: CompensationParams
    ros: RosParams
    stewart: StewartParams
    safety: SafetyParams
    realtime: RealtimeParams

    def flat(self) -> dict[str, Any]:
        """Dotted keys to plain values (tuples as lists), in schema order.

        The fields and keys are looked up once per process (`_flat_layout`): a sweep flattens
        one set per cell.
        """
        out: dict[str, Any] = {}
        for section, name, key in _flat_layout():
            value = getattr(getattr(self, section), name)
            out[key] = list(value) if isinstance(value, tuple) else value
        return out


@functools.cache
def _flat_layout() -> tuple[tuple[str, str, str], ...]:
    """(section, field name, dotted key) of every parameter, in schema order."""
    hints = typing.get_type_hints(Parameters)
    return tuple((section.name, f.name, f'{section.name}.{key_of(f)}')
                 for section in dataclasses.fields(Parameters)
                 for f in dataclasses.fields(hints[section.name]))


@dataclass(frozen=True)
class Spec:
    """One schema entry: its dotted key, type and rule."""

    key: str
    kind: Any
    rule: Rule
    unit: str
    doc: str
    per_dof: bool
    choices: tuple[str, ...]


def _schema() -> dict[str, Spec]:
    specs: dict[str, Spec] = {}
    for section in dataclasses.fields(Parameters):
        cls = typing.get_type_hints(Parameters)[section.name]
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            hint = hints[f.name]
            per_dof = typing.get_origin(hint) is tuple
            kind = typing.get_args(hint)[0] if per_dof else hint
            choices: tuple[str, ...] = ()
            if typing.get_origin(kind) is Literal:
                choices, kind = typing.get_args(kind), str
            specs[f'{section.name}.{key_of(f)}'] = Spec(
                f'{section.name}.{key_of(f)}', kind, f.metadata['rule'], f.metadata['unit'],
                f.metadata['doc'], per_dof, choices,
            )
    return specs


SCHEMA: dict[str, Spec] = _schema()
