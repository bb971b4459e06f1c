"""The study's five findings (MODEL.md §10), decided on runs with the measures defined there.

e_track = q_IP − q'_IP and e_ref = q_IP^ref − q'_IP per DoF; every maximum, RMS and
correlation is over all samples of the run; a run is compared with a reference
run of the same parameters (ideal transfer system, no NPC).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from rths_bringup.rundata import Array, RunData

Mask = npt.NDArray[np.bool_]
DOF = {'x': 0, 'y': 1, 'phi': 2}


@dataclass
class Finding:
    """One finding: does it hold here, and the numbers that decide it."""

    number: int
    claim: str
    holds: bool
    numbers: dict[str, float] = field(default_factory=dict)
    checks: list[str] = field(default_factory=list)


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
    """Pearson's correlation coefficient."""
    return float(np.corrcoef(a, b)[0, 1])


def contact_heights(run: RunData) -> tuple[Array, Array]:
    """Heights of heel CP1 and toe CP2: y_E ∓ (l_EXP/2)·sin φ_E (MODEL.md §3)."""
    if run.params is None:
        raise ValueError(f'{run.name}: the contact timeline needs exp.l (no params.yaml beside the bag)')
    half = 0.5 * run.params.exp.l
    lift = half * np.sin(run.beam[:, 2])
    return run.beam[:, 1] - lift, run.beam[:, 1] + lift


@dataclass
class ContactEvents:
    """One contact point (or the foot): first sample on the ground, last one, and how often it touched down."""

    first_contact_s: float | None
    last_contact_s: float | None
    touchdowns: int


def contact_events(t: Array, down: Mask) -> ContactEvents:
    """Events of a contact mask (True where the point is at or below the ground, y <= 0)."""
    if not down.any():
        return ContactEvents(None, None, 0)
    touchdowns = int(np.count_nonzero(down[1:] & ~down[:-1]) + int(down[0]))
    return ContactEvents(float(t[np.argmax(down)]), float(t[len(down) - 1 - np.argmax(down[::-1])]), touchdowns)


@dataclass
class ContactTimeline:
    """When the foot meets the ground: heel, toe, and the foot as a whole (any point down)."""

    heel: ContactEvents
    toe: ContactEvents
    foot: ContactEvents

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
        """Last sample with any point in contact."""
        return self.foot.last_contact_s


def contact_timeline(run: RunData) -> ContactTimeline:
    """Heel strike, flat foot and lift-off as MODEL.md §10 defines them, with touchdown counts."""
    heel, toe = contact_heights(run)
    heel_down, toe_down = heel <= 0.0, toe <= 0.0
    return ContactTimeline(contact_events(run.t, heel_down), contact_events(run.t, toe_down),
                           contact_events(run.t, heel_down | toe_down))


def _within(value: float | None, low: float, high: float) -> bool:
    return value is not None and low <= value <= high


def decide(runs: dict[str, RunData]) -> list[Finding]:
    """The five findings from the runs reference, no_npc, npc, high_damping, high_damping_reference."""
    ref, no_npc, npc = runs['reference'], runs['no_npc'], runs['npc']
    high, high_ref = runs['high_damping'], runs['high_damping_reference']
    out = []

    timeline = contact_timeline(ref)
    out.append(Finding(
        1, 'Reference: heel strike at 0.70-0.72 s, flat foot (toe down) at 1.14-1.16 s, lift-off at 3.4-3.6 s',
        _within(timeline.heel_strike, 0.70, 0.72) and _within(timeline.toe_down, 1.14, 1.16)
        and _within(timeline.lift_off, 3.4, 3.6),
        {'heel_strike_s': timeline.heel_strike or float('nan'), 'toe_down_s': timeline.toe_down or float('nan'),
         'lift_off_s': timeline.lift_off or float('nan'), 'heel_touchdowns': timeline.heel.touchdowns,
         'toe_touchdowns': timeline.toe.touchdowns},
        ['0.70 <= heel_strike_s <= 0.72', '1.14 <= toe_down_s <= 1.16', '3.4 <= lift_off_s <= 3.6']))

    dy, dx, dphi = (max_deviation(no_npc, ref, d) for d in ('y', 'x', 'phi'))
    out.append(Finding(
        2, 'RTHS without NPC: high-magnitude oscillations, mostly in y, little in phi',
        dy > 5e-3 and dy >= 3.0 * dx and dphi < 0.05,
        {'max_dev_y_m': dy, 'max_dev_x_m': dx, 'max_dev_phi_rad': dphi,
         'ratio_y_to_x': dy / dx if dx else float('inf')},
        ['max_dev_y_m > 0.005', 'max_dev_y_m >= 3 * max_dev_x_m', 'max_dev_phi_rad < 0.05']))

    dy_npc = max_deviation(npc, ref, 'y')
    rms_npc, rms_high = rms(tracking_error(npc, 'x')), rms(tracking_error(high, 'x'))
    out.append(Finding(
        3, 'RTHS with NPC: oscillations damped out, but tracking not improved',
        dy_npc < 1e-3 and rms_npc >= 0.5 * rms_high,
        {'max_dev_y_m': dy_npc, 'rms_e_track_x_npc_m': rms_npc, 'rms_e_track_x_high_damping_m': rms_high,
         'rms_ratio': rms_npc / rms_high},
        ['max_dev_y_m < 0.001', 'rms_e_track_x_npc_m >= 0.5 * rms_e_track_x_high_damping_m']))

    r_npc = pearson(tracking_error(npc, 'x'), reference_error(npc, ref, 'x'))
    r_high = pearson(tracking_error(high, 'x'), reference_error(high, high_ref, 'x'))
    out.append(Finding(
        4, 'Tracking and reference errors are correlated (x)', r_npc >= 0.5 and r_high >= 0.5,
        {'pearson_npc': r_npc, 'pearson_high_damping': r_high},
        ['pearson_npc >= 0.5', 'pearson_high_damping >= 0.5']))

    dy_high = max_deviation(high, high_ref, 'y')
    out.append(Finding(
        5, 'Higher numerical damping (k_d,x = k_d,y = 200 N s/m) is stable without NPC', dy_high < 1e-3,
        {'max_dev_y_m': dy_high}, ['max_dev_y_m < 0.001 (against a reference with the same damping)']))
    return out
