"""A run read back: its poses' angles are the nodes' own, bit for bit, on every machine (rths_analysis.rundata)."""

from __future__ import annotations

import math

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
