"""Tracking compensation before the actuator, per DoF (docs/MODEL.md §14): inverse, lead, ATS, ILC."""

from __future__ import annotations

from rths_comp.compensation import METHODS, cholesky_solve3, comp_constants, comp_start, compensate, identify
from rths_comp.compensator import Compensator, constants_of
from rths_comp.errors import CorrectionFileError
from rths_comp.ilc import (
    delays_tried,
    fitted_lag,
    identified_lag,
    lag_delay,
    lag_sums,
    learned,
    load_correction,
    model_inverse,
    save_correction,
    zero_phase_lowpass,
)

__all__ = ['METHODS', 'Compensator', 'CorrectionFileError', 'cholesky_solve3', 'comp_constants', 'comp_start',
           'compensate', 'constants_of', 'delays_tried', 'fitted_lag', 'identified_lag', 'identify', 'lag_delay',
           'lag_sums', 'learned', 'load_correction', 'model_inverse', 'save_correction', 'zero_phase_lowpass']
