"""ILC's trials in process on the fast engine, and the per-trial errors `rths ilc` tabulates (docs/MODEL.md §14).

`rths ilc` runs each trial into a run folder with its bag; the report's section runs the same
trials on the fast engine: the same correction from the same error (`next_correction`, with
`rths_comp.ilc.learned`), the same actuator identified between trials (`identified`) and the same
row per trial (`trial_errors`), written once here for both. The work between trials is compiled
(`rths_study.ilc_compiled`: the definitions' very operations, their bits).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rths_analysis.rundata import planar_pose
from rths_common.paramfiles import with_overrides
from rths_common.params import DOFS, Parameters
from rths_comp.compensation import comp_constants
from rths_comp.ilc import lag_delay, save_correction
from rths_study.ilc_compiled import identified_lag, learned_column, pose_fields
from rths_study.sweep import reference_of

if TYPE_CHECKING:
    from collections.abc import Callable

Array = np.ndarray[Any, np.dtype[np.float64]]
COLUMNS = ('trial', 'peak_dev_y_mm', 'peak_e_track_x_mm', 'peak_e_track_y_mm', 'peak_e_track_phi_mrad',
           'rms_e_track_x_mm', 'rms_e_track_y_mm', 'rms_e_track_phi_mrad')
"""A trial's row: the disc's peak y deviation from the reference first (fidelity), the tracking error beside."""


def trial_errors(q_ip: Array, q_ip_actual: Array, disc_y: Array, disc_y_reference: Array) -> dict[str, float]:
    """A trial's row (`COLUMNS` but the trial): peak |y_N − y_N,ref|, peak and RMS e_track = q_IP − q'_IP per DoF.

    ``q_ip`` and ``q_ip_actual`` are (exchanges, 3); the deviation over the samples both runs have (NaN: none,
    a run that diverged at its start).
    """
    e = q_ip - q_ip_actual
    n = min(len(disc_y), len(disc_y_reference))
    row = {'peak_dev_y_mm': 1e3 * float(np.max(np.abs(disc_y[:n] - disc_y_reference[:n]))) if n else math.nan}
    for i, dof in enumerate(DOFS):
        unit, scale = ('mrad', 1e3) if dof == 'phi' else ('mm', 1e3)
        row[f'peak_e_track_{dof}_{unit}'] = scale * float(np.max(np.abs(e[:, i]))) if len(e) else math.nan
        row[f'rms_e_track_{dof}_{unit}'] = scale * math.sqrt(float(np.mean(e[:, i] ** 2))) if len(e) else math.nan
    return row


def next_correction(params: Parameters, e: Array, last: Array) -> Array:
    """u_{k+1} per DoF from trial k's tracking error e = q_IP − q'_IP (rows per exchange; `rths_comp.ilc.learned`).

    Compiled (`ilc_compiled.learned_column`): the same function, the same bits.
    """
    c, t_x = params.compensation, params.run.dt_exchange
    alpha = min(1.0, 2.0 * math.pi * c.ilc_q_bandwidth * t_x)
    columns = []
    for i in range(3):  # L's weights are the nominal inverse's (compensation.model.*), whatever the base
        weights = comp_constants('inverse', c.model_f_n[i], c.model_zeta[i], c.model_delay[i], c.bandwidth[i],
                                 c.lead_time[i], c.lead_order, c.ats_window, c.ats_warmup, c.ats_regularization,
                                 c.ats_a0_min, c.ats_a0_max, c.ats_a1_max, c.ats_a2_max, t_x, i == 2)
        columns.append(learned_column(last[:, i], e[:, i], c.ilc_gain[i], weights[1], weights[2], alpha,
                                      c.ilc_bound[i]))
    return np.array(columns, dtype=np.float64).T


def identified(params: Parameters, command: Array, measured: Array) -> dict[str, str]:
    """The next trial's compensation.model.* (and lead.time with the lead base) from this trial's c and q'_IP.

    Per DoF the lag fitted to the command and the motion (`rths_comp.ilc.identified_lag`, its sums
    compiled: `ilc_compiled.identified_lag`; rows per exchange); a DoF that did not tell keeps its values.
    """
    c = params.compensation
    f_n, zeta, delay = list(c.model_f_n), list(c.model_zeta), list(c.model_delay)
    for i in range(3):
        fit = identified_lag(command[:, i], measured[:, i], params.run.dt_exchange)
        if fit is not None:
            f_n[i], zeta[i], delay[i] = fit
    changes = {'compensation.model.f_n': repr(f_n), 'compensation.model.zeta': repr(zeta),
               'compensation.model.delay': repr(delay)}
    if c.ilc_base == 'lead':
        changes['compensation.lead.time'] = repr([lag_delay(*m) for m in zip(f_n, zeta, delay, strict=True)])
    return changes


def as_recorded(poses: Array) -> Array:
    """(x, y, φ) rows as `rths ilc` reads them from its bags: each pose as its message carries it, read back.

    The encoder's fields (`rths_common.planar.pose_to_fields`) and the reader's decoding
    (`rths_analysis.rundata.planar_pose`): the learning and the identification see the same numbers either way.
    The encoding compiled over the rows (`ilc_compiled.pose_fields`, pose_to_fields itself).
    """
    return planar_pose(pose_fields(poses))


def run_trials(params: Parameters, trials: int, folder: Path,
               say: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """``trials`` trials of ``compensation.method=ilc`` on the fast engine, each learning from the one before.

    The corrections go to ``folder`` (trial_NN.npy, which the next trial reads, as `rths ilc`'s);
    one row per trial (`COLUMNS`, and ``diverged``); a trial that diverges ends the series.
    """
    from rths_engine.fast_rig import simulate_loop  # noqa: PLC0415 - numba loads slowly

    params = with_overrides(params, **{'compensation.method': 'ilc', 'compensation.ilc.correction': "''"})
    reference = simulate_loop(reference_of(params))  # as a sweep's: the Cartesian loop, ideal, no NPC
    folder.mkdir(parents=True, exist_ok=True)
    width = max(2, len(str(trials)))
    correction: Array = np.zeros((params.run.exchanges, 3))
    rows: list[dict[str, Any]] = []
    for k in range(1, trials + 1):
        run = simulate_loop(params)
        q_ip, q_act = as_recorded(run.block('q_ip_x')), as_recorded(run.block('q_ip_actual_x'))
        rows.append({'trial': k, **trial_errors(q_ip, q_act, run.column('y_num'), reference.column('y_num')),
                     'diverged': run.diverged})
        if say:
            say(f'  ILC trial {k}: peak y deviation {rows[-1]["peak_dev_y_mm"]:.4g} mm, peak e_track,y '
                f'{rows[-1]["peak_e_track_y_mm"]:.4g} mm' + (' (diverged)' if run.diverged else ''))
        if run.diverged or k == trials:
            break
        correction = next_correction(params, q_ip - q_act, correction)
        path = folder / f'trial_{k + 1:0{width}d}.npy'
        save_correction(path, correction)
        changes = identified(params, as_recorded(run.block('c_x')), q_act) if params.compensation.ilc_identify else {}
        params = with_overrides(params, **changes, **{'compensation.ilc.correction': repr(str(path.resolve()))})
    return rows
