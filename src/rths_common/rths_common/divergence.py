"""When a run has diverged (MODEL.md §10): a state not finite, or a pose coordinate beyond the bound."""

from __future__ import annotations

import math
from typing import Protocol


class RigidBody(Protocol):
    """A planar body's state: pose (x, y, φ) and rates (vx, vy, vphi)."""

    x: float
    y: float
    phi: float
    vx: float
    vy: float
    vphi: float


def diverged(body: RigidBody, bound: float) -> bool:
    """|x|, |y| or |φ| above ``bound`` (m, rad), or any state NaN or infinite (NaN fails every comparison)."""
    return not (pose_within((body.x, body.y, body.phi), bound) and math.isfinite(body.vx + body.vy + body.vphi))


def pose_within(pose: tuple[float, float, float], bound: float) -> bool:
    """|x|, |y| and |φ| at most ``bound`` (m, rad): the pose half of `diverged`, for a pose known ahead of its rates."""
    x, y, phi = pose
    return abs(x) <= bound and abs(y) <= bound and abs(phi) <= bound


def describe(name: str, body: RigidBody) -> str:
    """The state, for the report of a divergence."""
    return f'{name} at {(body.x, body.y, body.phi)} moving {(body.vx, body.vy, body.vphi)}'
