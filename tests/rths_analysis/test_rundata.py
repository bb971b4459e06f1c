"""A run read back: its poses' angles are the nodes' own, bit for bit, on every machine (rths_analysis.rundata)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np

from rths_analysis.rundata import planar_pose
from rths_common.planar import pose_from_fields, pose_to_fields


def test_a_pose_s_angle_is_libm_s_whatever_simd_numpy_dispatches_to() -> None:
    """φ = 2·atan2(q_z, q_w) as `pose_from_fields` decodes it in a node, not numpy's arctan2.

    On a CPU with AVX-512 numpy's arctan2 is SIMD code whose last bits differ from libm's in some 8 % of
    these angles, so an analysis by numpy read a run differently on such a machine.
    """
    rng = np.random.default_rng(21)
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, 20_000), rng.normal(0.0, 1e-3, 20_000),
                             [0.0, -0.0, math.pi / 2, -math.pi / 2, 1e-300, 3.0]])
    fields = np.array([pose_to_fields((0.1, -0.2, float(phi))) for phi in angles])
    fields[:, 5:] *= rng.uniform(0.5, 2.0, (len(fields), 1))  # a quaternion not of unit length: atan2 does not mind
    read = planar_pose(fields)
    decoded = np.array([pose_from_fields(tuple(row)) for row in fields.tolist()])
    assert read.shape == decoded.shape == (len(angles), 3)
    assert np.array_equal(read.view(np.uint64), decoded.view(np.uint64))  # bit for bit, signed zeros too


def test_a_run_s_analysis_is_the_same_with_numpy_s_wide_simd_off(tmp_path) -> None:
    """`rths analyze --json` of a run against its reference, in a subprocess as it is, one per OpenBLAS kernel the CPU
    can run and one with numpy's SIMD targets beyond AVX2 turned off (AVX-512): the same text, to the last digit.

    AVX2 with FMA (X86_V3) stays on: numpy's complex products fuse there, so a machine without it differs in the
    delay's last bits, as glibc's FMA variants of sin or atan do (docs/ARCHITECTURE.md).
    """
    from rths_bringup.runs import create_run_dir, simulate
    from tests.rths_stewart.test_digests import KERNELS, cpu_flags, numpy_wide_simd
    from tests.support import ROOT, scenario

    for name in ('reference', 'npc'):
        create_run_dir(tmp_path / name, overwrite=False)
        summary = simulate(scenario(name, 'run.t_stop=1.2'), tmp_path / name, scenario=name, storage='mcap',
                           parameter_files=[], overrides=[])
        assert summary.finished
    wide = [name for name in numpy_wide_simd() if name != 'X86_V3']
    flags = cpu_flags()
    settings: list[dict[str, str]] = [{}, *({'OPENBLAS_CORETYPE': k} for k, flag in KERNELS.items() if flag in flags)]
    if wide:
        settings.append({'NPY_DISABLE_CPU_FEATURES': ' '.join(wide)})
    command = [sys.executable, '-m', 'rths_bringup', 'analyze', str(tmp_path / 'npc'), '-r',
               str(tmp_path / 'reference'), '--json']
    printed = []
    for setting in settings:
        done = subprocess.run(command, cwd=ROOT, env={**os.environ, **setting}, capture_output=True, text=True,
                              timeout=300, check=False)
        assert done.returncode == 0, done.stderr[-2000:]
        printed.append(done.stdout)
    assert '"deviation_peak"' in printed[0]
    differ = [setting for setting, text in zip(settings, printed, strict=True) if text != printed[0]]
    assert not differ, f'the analysis differs with {differ}'
