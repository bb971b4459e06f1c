"""The study's five findings (docs/MODEL.md §10), decided on runs with the measures defined there.

e_track = q_IP − q'_IP and e_ref = q_IP^ref − q'_IP per DoF; every maximum, RMS and
correlation is over all samples of the run; a run is compared with a reference
run of the same parameters (ideal transfer system, no NPC). Where a run ended early (diverged,
or stopped by the supervisor) each finding is judged on what exists or not at all, as
docs/ANALYSIS.md ("Runs that end early") gives finding by finding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rths_analysis.divergence import EarlyEnd, early_end, paired, samples_before
from rths_analysis.elementwise import by_libm
from rths_analysis.rundata import Array, RunData

Mask = npt.NDArray[np.bool_]
DOF = {'x': 0, 'y': 1, 'phi': 2}


@dataclass
class Finding:
    """One finding: does it hold here, and the numbers that decide it."""

    number: int
    claim: str
    holds: bool | None
    """True or False; None where it cannot be judged (``judged`` says why)."""
    numbers: dict[str, float] = field(default_factory=dict)
    """The deciding numbers in SI units (m, rad, s), keyed by name and unit."""
    checks: list[str] = field(default_factory=list)
    """The criteria as a reader states them, in the report's units (mm, mrad, s)."""
    source: str = ''
    """Where the criterion comes from: the study's statement and docs/MODEL.md §10's threshold."""
    judged: str = ''
    """How it was judged where a run it needs ended early: why not, or on what (empty: on complete runs)."""
    measured_over: str = ''
    """Over which samples the numbers are, where not every run's whole (before a run ended early)."""

    @property
    def verdict(self) -> str:
        """'holds', 'does not hold' or 'not judged'."""
        return 'not judged' if self.holds is None else 'holds' if self.holds else 'does not hold'


def _same_length(run: RunData, ref: RunData) -> int:
    if len(run.t) != len(ref.t):
        raise ValueError(f'{run.name} has {len(run.t)} samples, its reference {ref.name} {len(ref.t)}: '
                         'compare complete runs')
    return len(run.t)


def max_deviation(run: RunData, ref: RunData, dof: str) -> float:
    """Max |q_N − q_N^ref| of the disc's centre coordinate or angle."""
    _same_length(run, ref)
    return float(np.max(np.abs(run.disc[:, DOF[dof]] - ref.disc[:, DOF[dof]])))


def tracking_error(run: RunData, dof: str) -> Array:
    """e_track = q_IP − q'_IP."""
    return run.q_ip[:, DOF[dof]] - run.q_ip_actual[:, DOF[dof]]


def reference_error(run: RunData, ref: RunData, dof: str) -> Array:
    """e_ref = q_IP^ref − q'_IP."""
    _same_length(run, ref)
    return ref.q_ip[:, DOF[dof]] - run.q_ip_actual[:, DOF[dof]]


def rms(values: Array) -> float:
    """Root mean square over every sample."""
    return float(np.sqrt(np.mean(np.square(values))))


def pearson(a: Array, b: Array) -> float:
    """Pearson's correlation coefficient.

    By numpy's sums: np.corrcoef's products are BLAS, whose kernels (and last bits) OpenBLAS picks per CPU.
    """
    da, db = a - a.mean(), b - b.mean()
    return float(np.sum(da * db) / np.sqrt(np.sum(da * da) * np.sum(db * db)))


def contact_heights(run: RunData) -> tuple[Array, Array]:
    """Heights of heel CP1 and toe CP2: y_E ∓ (l_EXP/2)·sin φ_E (docs/MODEL.md §3)."""
    if run.params is None:
        raise ValueError(f'{run.name}: the contact timeline needs exp.l (no params.yaml beside the bag)')
    half = 0.5 * run.params.exp.l
    lift = half * by_libm(math.sin, run.beam[:, 2])
    return run.beam[:, 1] - lift, run.beam[:, 1] + lift


def contact_forces(run: RunData) -> tuple[Mask, Mask]:
    """Heel and toe in contact where their ground reaction is non-zero: the timeline of a bag without params.yaml.

    The contact force is zero exactly where a point is airborne (docs/MODEL.md §5); at y = 0 and while a
    point rises faster than v_y,max it is zero in contact too, so such samples count as airborne here.
    """
    return np.any(run.heel != 0.0, axis=1), np.any(run.toe != 0.0, axis=1)


@dataclass
class ContactEvents:
    """One contact point (or the foot): first sample on the ground, last one, and how often it touched down.

    ``until_end``: still in contact at the run's last sample, so the run shows no lift-off.
    """

    first_contact_s: float | None
    last_contact_s: float | None
    touchdowns: int
    until_end: bool = False

    @property
    def lift_off_s(self) -> float | None:
        """The last sample in contact, if the point left the ground within the run."""
        return None if self.until_end else self.last_contact_s


def contact_events(t: Array, down: Mask) -> ContactEvents:
    """Events of a contact mask (True where the point is at or below the ground, y <= 0)."""
    if not down.any():
        return ContactEvents(None, None, 0)
    touchdowns = int(np.count_nonzero(down[1:] & ~down[:-1]) + int(down[0]))
    return ContactEvents(float(t[np.argmax(down)]), float(t[len(down) - 1 - np.argmax(down[::-1])]), touchdowns,
                         bool(down[-1]))


@dataclass
class ContactTimeline:
    """When the foot meets the ground: heel, toe, and the foot as a whole (any point down)."""

    heel: ContactEvents
    toe: ContactEvents
    foot: ContactEvents
    source: str = 'heights'
    """'heights' (contact-point heights from the beam's pose and exp.l) or 'forces' (the contact-force topics)."""

    @property
    def heel_strike(self) -> float | None:
        """First sample with the heel down."""
        return self.heel.first_contact_s

    @property
    def toe_down(self) -> float | None:
        """First sample with the toe down: flat foot."""
        return self.toe.first_contact_s

    @property
    def lift_off(self) -> float | None:
        """Last sample with any point in contact; None if the foot is still down at the run's end."""
        return self.foot.lift_off_s


def contact_timeline(run: RunData) -> ContactTimeline:
    """Heel strike, flat foot and lift-off as docs/MODEL.md §10 defines them, with touchdown counts.

    From the contact-point heights where the run has its parameters (exp.l), else from the contact forces.
    """
    if run.params is not None:
        heel, toe = contact_heights(run)
        heel_down, toe_down = heel <= 0.0, toe <= 0.0
        source = 'heights'
    else:
        heel_down, toe_down = contact_forces(run)
        source = 'forces'
    return ContactTimeline(contact_events(run.t, heel_down), contact_events(run.t, toe_down),
                           contact_events(run.t, heel_down | toe_down), source)


def _or_nan(value: float | None) -> float:
    return float('nan') if value is None else value


def _within(value: float | None, low: float, high: float) -> bool:
    return value is not None and low <= value <= high


Ends = dict[str, EarlyEnd]


def _not_judged(finding: Finding, end: EarlyEnd, why: str) -> Finding:
    finding.holds, finding.judged = None, f'{end}; {why}'
    return finding


def _over(pairs: list[tuple[RunData, RunData, EarlyEnd | None]]) -> str:
    return '; '.join(samples_before(end, run) for run, _, end in pairs if end is not None)


def decide(runs: dict[str, RunData]) -> list[Finding]:
    """The five findings from the runs reference, no_npc, npc, high_damping, high_damping_reference.

    A run that ended early is compared with its reference over the samples before its end; each
    finding is judged on them where that is honest, and is otherwise not judged (``holds`` None),
    its ``judged`` saying why.
    """
    ends = {name: end for name, run in runs.items() if (end := early_end(run)) is not None}
    return [_gait(runs['reference'], ends), _without_npc(runs, ends), _with_npc(runs, ends),
            _correlated(runs, ends), _high_damping(runs, ends)]


def _gait(ref: RunData, ends: Ends) -> Finding:
    timeline = contact_timeline(ref)
    finding = Finding(
        1, 'Reference: heel strike at 0.70–0.72 s, flat foot (toe down) at 1.14–1.16 s, lift-off at 3.4–3.6 s',
        _within(timeline.heel_strike, 0.70, 0.72) and _within(timeline.toe_down, 1.14, 1.16)
        and _within(timeline.lift_off, 3.4, 3.6),
        {'heel_strike_s': _or_nan(timeline.heel_strike), 'toe_down_s': _or_nan(timeline.toe_down),
         'lift_off_s': _or_nan(timeline.lift_off), 'heel_touchdowns': timeline.heel.touchdowns,
         'toe_touchdowns': timeline.toe.touchdowns},
        ['heel strike within 0.70–0.72 s', 'toe down within 1.14–1.16 s', 'lift-off within 3.4–3.6 s'],
        'the study\'s reference gait, heel strike, then flat foot, then lift-off; the time windows are '
        'docs/MODEL.md §10\'s [decision]')
    if 'reference' in ends:
        finding.measured_over = samples_before(ends['reference'], ref)
        return _not_judged(finding, ends['reference'], 'the gait is that of the whole reference run')
    return finding


def _without_npc(runs: dict[str, RunData], ends: Ends) -> Finding:
    pair = paired(runs['no_npc'], runs['reference'])
    dy, dx, dphi = (max_deviation(pair[0], pair[1], d) for d in ('y', 'x', 'phi'))
    finding = Finding(
        2, 'RTHS without NPC: high-magnitude oscillations, mostly in y, little in φ',
        dy > 5e-3 and dy >= 3.0 * dx and dphi < 0.05,
        {'max_dev_y_m': dy, 'max_dev_x_m': dx, 'max_dev_phi_rad': dphi,
         'ratio_y_to_x': dy / dx if dx else float('inf')},
        ['max |Δy_N| > 5 mm', 'max |Δy_N| ≥ 3 × max |Δx_N|', 'max |Δφ_N| < 50 mrad'],
        'the study: without NPC the loop oscillates with high magnitude, mostly in y; "high" as centimetres '
        '(over 5 mm), "mostly" as three times x, "little in φ" as below 50 mrad: docs/MODEL.md §10 [decision]',
        measured_over=_over([pair]))
    for name in ('reference', 'no_npc'):
        if name in ends:
            return _not_judged(finding, ends[name], 'the finding compares maxima over the whole run, which a run '
                                                     'that ended early does not have')
    return finding


def _with_npc(runs: dict[str, RunData], ends: Ends) -> Finding:
    pair = paired(runs['npc'], runs['reference'])
    dy_npc = max_deviation(pair[0], pair[1], 'y')
    rms_npc, rms_high = rms(tracking_error(runs['npc'], 'x')), rms(tracking_error(runs['high_damping'], 'x'))
    finding = Finding(
        3, 'RTHS with NPC: oscillations damped out, but tracking not improved',
        dy_npc < 1e-3 and rms_npc >= 0.5 * rms_high,
        {'max_dev_y_m': dy_npc, 'rms_e_track_x_npc_m': rms_npc, 'rms_e_track_x_high_damping_m': rms_high,
         'rms_ratio': rms_npc / rms_high},
        ['max |Δy_N| < 1 mm', 'RMS e_track,x (npc) ≥ 0.5 × RMS e_track,x (high_damping)'],
        'the study: NPC damps the oscillations out but does not improve tracking; "damped out" as below '
        '1 mm, "not improved" as at least half the stable high_damping run\'s error: docs/MODEL.md §10 [decision]',
        measured_over=_over([pair]))
    if 'reference' in ends:
        return _not_judged(finding, ends['reference'], 'there is no reference to compare with beyond it')
    npc = ends.get('npc')
    if npc is not None and npc.diverged:
        finding.holds = False
        finding.judged = (f'{npc}, so its oscillations were not damped out (a diverged run passes every bound); '
                          'the numbers are of the samples before')
        return finding
    for name, why in (('npc', 'a stop that is no divergence (the supervisor\'s, the rig\'s) says nothing of the '
                              'loop\'s own damping'),
                      ('high_damping', 'the second criterion compares with the whole, stable high_damping run')):
        if name in ends:
            return _not_judged(finding, ends[name], why)
    return finding


def _correlated(runs: dict[str, RunData], ends: Ends) -> Finding:
    npc = paired(runs['npc'], runs['reference'])
    high = paired(runs['high_damping'], runs['high_damping_reference'])
    r_npc = pearson(tracking_error(npc[0], 'x'), reference_error(npc[0], npc[1], 'x'))
    r_high = pearson(tracking_error(high[0], 'x'), reference_error(high[0], high[1], 'x'))
    finding = Finding(
        4, 'Tracking and reference errors are correlated (x)', r_npc >= 0.5 and r_high >= 0.5,
        {'pearson_npc': r_npc, 'pearson_high_damping': r_high},
        ['r(e_track,x, e_ref,x) ≥ 0.5 in npc', 'r(e_track,x, e_ref,x) ≥ 0.5 in high_damping'],
        'the study: tracking and reference errors are correlated; "correlated" as Pearson r ≥ 0.5: '
        'docs/MODEL.md §10 [decision]', measured_over=_over([npc, high]))
    for name in ('reference', 'npc', 'high_damping', 'high_damping_reference'):
        if name in ends:
            return _not_judged(finding, ends[name], 'Pearson\'s r is of the whole runs, and a run that ends early is '
                                                     'not whole (its last samples would weigh most)')
    return finding


def _high_damping(runs: dict[str, RunData], ends: Ends) -> Finding:
    pair = paired(runs['high_damping'], runs['high_damping_reference'])
    dy_high = max_deviation(pair[0], pair[1], 'y')
    finding = Finding(
        5, 'Higher numerical damping (k_d,x = k_d,y = 200 N s/m) is stable without NPC', dy_high < 1e-3,
        {'max_dev_y_m': dy_high}, ['max |Δy_N| < 1 mm against a reference with the same damping'],
        'the study: with k_d,x = k_d,y = 200 N s/m the loop is stable without NPC; "stable" as within 1 mm '
        'of its own reference run: docs/MODEL.md §10 [decision]', measured_over=_over([pair]))
    if 'high_damping_reference' in ends:
        return _not_judged(finding, ends['high_damping_reference'], 'there is no reference to compare with '
                                                                     'beyond it')
    high = ends.get('high_damping')
    if high is not None and high.diverged:
        finding.holds = False
        finding.judged = f'{high}, so it is not stable; the number is of the samples before'
        return finding
    if high is not None:
        return _not_judged(finding, high, 'a stop that is no divergence (the supervisor\'s, the rig\'s) says '
                                          'nothing of the loop\'s own stability')
    return finding
