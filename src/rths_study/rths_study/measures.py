"""What a sweep records of one run against its own reference run (docs/ANALYSIS.md, "Sweeps").

Every measure is computed from the rows at the exchange instants, over the samples the run and
its reference both have (a diverged run: those before it stopped).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rths_common.params import DOFS
from rths_engine.fast import FastRun
from rths_study import reductions
from rths_study.benchmark import ReferenceScales

Row = dict[str, Any]
MEASURES = tuple(f'{name}_{dof}' for name in ('deviation', 'nrms_track', 'nrms_ref', 'peak_track', 'rms_track',
                                              'peak_ref', 'rms_ref', 'delay_ms', 'npc_energy',
                                              *(f'J{i}' for i in range(1, 10)), 'fei_amplitude', 'fei_phase',
                                              'fei_delay_ms') for dof in DOFS)
"""Every per-DoF number a sweep records of a run (with rths_study.benchmark's), e.g. for a map's colour."""
CRITERIA = tuple(m for m in MEASURES if m.startswith(('J', 'fei_', 'delay_ms_')))
"""Those of `MEASURES` that rths_study.benchmark.of_runs computes (the J-criteria, the FEI, the delay): a sweep
without its criteria (``rths sweep --no-criteria``) has none of them."""


def _rms(values: np.ndarray[Any, np.dtype[np.float64]]) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if len(values) else math.nan


def _peak(values: np.ndarray[Any, np.dtype[np.float64]]) -> float:
    return float(np.max(np.abs(values))) if len(values) else math.nan


def _excursion_rms(command: np.ndarray[Any, np.dtype[np.float64]]) -> float:
    """RMS(c − c_0), the scale of `_nrms`."""
    return _rms(command - command[0]) if len(command) else math.nan


def _nrms(rms: float, scale: float) -> float:
    """RMS(e) / RMS(c − c_0): normalised by the command's excursion (docs/ANALYSIS.md)."""
    return rms / scale if scale else math.nan


def run_measures(run: FastRun, reference: FastRun, scales: ReferenceScales | None = None) -> Row:
    """Verdict, deviation from the reference, tracking and reference errors (NRMS, peak, RMS), NPC energy, per DoF.

    The delay comes with the benchmark criteria (rths_study.benchmark.criteria), from the same sums as J1.
    ``scales``: the reference's `rths_study.benchmark.reference_scales`, which keeps its RMS(q_ref − q_ref₀).
    """
    t_x = run.dt * run.exchange_every
    n = min(len(run.rows), len(reference.rows))
    out: Row = {'verdict': 'diverged' if run.diverged else 'stopped' if run.stopped else 'stable',
                'diverged_at_s': run.divergence * run.dt if run.divergence is not None else None,
                'reference_diverged': reference.diverged, 'samples': len(run.rows)}
    if run.stopped:  # on the rig: the supervisor held or aborted it, or a leg's stroke refused a command
        out['reason'] = run.stopped
    q_ref = reference.block('q_ip_x')[:n].T
    ref_scales = scales.kept('excursion_rms', n, _excursion_rms) if scales else [_excursion_rms(q) for q in q_ref]
    rows = np.array([run.names.index(name) for name in ('x_num', 'q_ip_x', 'q_ip_actual_x', 'f_d_x')]
                    + [reference.names.index(name) for name in ('x_num', 'q_ip_x')], dtype=np.int64)
    numbers = reductions.tracking(np.ascontiguousarray(run.signals), np.ascontiguousarray(reference.signals), rows,
                                  n, t_x, DOFS.index('phi'))  # every DoF's numbers in one compiled pass
    for i, dof in enumerate(DOFS):
        deviation, rms_track, excursion, rms_ref, peak_track, peak_ref, energy = (float(v) for v in numbers[i])
        out[f'deviation_{dof}'] = deviation
        out[f'nrms_track_{dof}'] = _nrms(rms_track, excursion)
        out[f'nrms_ref_{dof}'] = _nrms(rms_ref, ref_scales[i])
        out[f'peak_track_{dof}'] = peak_track
        out[f'rms_track_{dof}'] = rms_track
        out[f'peak_ref_{dof}'] = peak_ref
        out[f'rms_ref_{dof}'] = rms_ref
        out[f'npc_energy_{dof}'] = energy
    if reference.diverged:  # no reference to compare with: its measures say nothing
        out.update({k: math.nan for k in out if k.startswith(('deviation_', 'nrms_ref_', 'peak_ref_', 'rms_ref_'))})
    return out


def _cell(row: Row) -> str:
    return ', '.join(f'{k}={v}' for k, v in row.get('overrides', {}).items()) or 'the base'


def ended_early(rows: list[Row], shown: int = 3) -> str:
    """The runs that diverged, each at its t, and those that failed to start, in words ('' if none).

    '2 diverged (npc.g_p.y=800, run.exchange_every=5 at t = 0.0422 s; …); 1 reference diverged'.
    """
    diverged = sorted((r for r in rows if r.get('verdict') == 'diverged'), key=lambda r: r['diverged_at_s'])
    failed = [r for r in rows if r.get('verdict') == 'failed']
    references = sum(bool(r.get('reference_diverged')) for r in rows if r.get('verdict') == 'stable')
    parts = []
    if diverged:
        listed = '; '.join(f'{_cell(r)} at t = {r["diverged_at_s"]:.4g} s' for r in diverged[:shown])
        more = f'; {len(diverged) - shown} more' if len(diverged) > shown else ''
        parts.append(f'{len(diverged)} diverged ({listed}{more})')
    if failed:
        parts.append(f'{len(failed)} could not start ({_cell(failed[0])}: {failed[0].get("reason")})')
    if references:
        parts.append(f'{references} stable with a diverged reference (no reference measures)')
    return '; '.join(parts)
