"""The compensation section of the schema (docs/MODEL.md §14): a section of its own, it is the longest."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from rths_common.fields import Triple, _p


@dataclass(frozen=True)
class CompensationParams:
    """Tracking compensation between q_IP and the actuator (docs/MODEL.md §14); 'none' is the loop without it."""

    method: Literal['none', 'inverse', 'lead', 'ats', 'ilc'] = _p(
        '', "'none': the actuator gets q_IP; 'inverse': the nominal lag's inverse; 'lead': polynomial "
        "extrapolation by a lead time; 'ats': adaptive time series (coefficients identified online); 'ilc': a "
        "feedforward correction learned over trials (compensation.ilc.correction)")
    model_f_n: Triple = _p('Hz', "the nominal actuator's f_n per DoF (never transfer.f_n)", 'positive', 'model.f_n')
    model_zeta: Triple = _p('1', "the nominal actuator's damping ratio, per DoF", 'non_negative', 'model.zeta')
    model_delay: Triple = _p('s', "the nominal actuator's pure delay, per DoF", 'non_negative', 'model.delay')
    bandwidth: Triple = _p('Hz', "inverse, ats: the correction's low-pass f_c per DoF, at most 1/(2π·T_x) (unfiltered "
                           'there)', 'positive')
    lead_time: Triple = _p('s', 'lead: the lead time τ_L per DoF', 'non_negative', 'lead.time')
    lead_order: int = _p('1', 'lead: the order n of the extrapolating polynomial, 1–3', 'positive', 'lead.order')
    ats_window: float = _p('s', 'ats: length T_w of the exponential least-squares window, above T_x', 'positive',
                           key='ats.window')
    ats_warmup: float = _p('s', 'ats: the nominal coefficients until this time', 'non_negative', 'ats.warmup')
    ats_regularization: float = _p('1', 'ats: ridge ρ towards the nominal coefficients, relative to the data',
                                   'positive', 'ats.regularization')
    ats_a0_min: float = _p('1', 'ats: lower bound of the amplitude coefficient θ_0', 'positive', 'ats.a0_min')
    ats_a0_max: float = _p('1', 'ats: upper bound of the amplitude coefficient θ_0', 'positive', 'ats.a0_max')
    ats_a1_max: float = _p('s', 'ats: upper bound of the rate coefficient θ_1 (lower bound 0)', 'non_negative',
                           'ats.a1_max')
    ats_a2_max: float = _p('s²', 'ats: upper bound of the acceleration coefficient θ_2 (lower bound 0)', 'non_negative',
                           'ats.a2_max')

    ilc_correction: str = _p('', "ilc: the correction per exchange, a .npy of shape (exchanges, 3) (x, y, φ) as "
                             "rths_comp.ilc writes it; '' none (the first trial)", key='ilc.correction')
    ilc_base: Literal['none', 'lead', 'inverse'] = _p(
        '', "ilc: the feedback compensator within each trial that the learned correction adds to ('lead' or "
        "'inverse' with their own parameters; 'none': c = q_IP + u)", key='ilc.base')
    ilc_identify: bool = _p('', "ilc: after each trial, fit the lag to its command and motion and use it for the next "
                            "trial (compensation.model.*, and lead.time for the lead base)", key='ilc.identify')
    ilc_gain: Triple = _p('1', 'ilc: learning gain γ per DoF', 'non_negative', 'ilc.gain')
    ilc_q_bandwidth: float = _p('Hz', "ilc: the Q-filter's bandwidth (zero phase: forward, then backward)", 'positive',
                                'ilc.q_bandwidth')
    ilc_bound: Triple = _p('m, m, rad', 'ilc: the correction is clamped to ± this per DoF', 'positive', 'ilc.bound')
