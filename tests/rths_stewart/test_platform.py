"""The joint-space twin (docs/MODEL.md §13): leg servos against the analytic lag, the platform against the §7 twin."""

from __future__ import annotations

import dataclasses
import math
from functools import cache

import numpy as np
import pytest

from rths_common.params import Parameters, StewartParams
from rths_stewart.errors import SingularPoseError, WorkspaceError
from rths_stewart.legs import CascadeLegs, LagLegs
from rths_stewart.platform import PlatformTwin
from rths_transfer.actuator import TransferSystem
from tests.support import scenario

DT = 1e-4
Q_0 = (0.017, 0.069, 0.2)


@cache
def params() -> Parameters:
    return scenario(None)


def stewart(**changes: object) -> StewartParams:
    return dataclasses.replace(params().stewart, **changes)  # type: ignore[arg-type]


def analytic_step(t: float, f_n: float, zeta: float) -> float:
    """Unit step response of ω²/(s² + 2ζω·s + ω²), 0 < ζ < 1."""
    w = 2 * math.pi * f_n
    wd = w * math.sqrt(1 - zeta * zeta)
    return 1 - math.exp(-zeta * w * t) * (math.cos(wd * t) + zeta / math.sqrt(1 - zeta * zeta) * math.sin(wd * t))


def leg_step_error(legs: LagLegs | CascadeLegs, height: float, dt: float, seconds: float = 0.5) -> float:
    """Largest |L − height·step(t)| over every leg, as a fraction of the step."""
    p = params().stewart
    worst = 0.0
    for k in range(round(seconds / dt)):
        expected = height * analytic_step(k * dt, p.f_n, p.zeta)
        worst = max(worst, *(abs(length - expected) for length in legs.lengths))
        legs.advance([height] * 6, [0.0] * 6, dt)
    return worst / height


def test_lag_leg_step_against_the_analytic_response():
    p = params().stewart
    coarse = leg_step_error(LagLegs(p, [0.0] * 6, [0.0] * 6), 1e-3, DT)
    fine = leg_step_error(LagLegs(p, [0.0] * 6, [0.0] * 6), 1e-3, DT / 10)
    assert coarse < 5e-3  # forward Euler at ΔT
    assert 8 < coarse / fine < 12  # and it converges to the analytic response at first order


def test_cascade_leg_step_close_to_the_lag():
    """The default gains make P-PI-PI the lag behind a fast force loop: within 1 % of the step."""
    p = params().stewart
    assert leg_step_error(CascadeLegs(p, [0.0] * 6, [0.0] * 6), 1e-3, DT) < 0.01
    # with a slower drive the force loop's lag shows: the same gains rules, further from the analytic response
    slow = stewart(tau_drive=0.005, k_i_force=p.k_force / 0.005)
    assert leg_step_error(CascadeLegs(slow, [0.0] * 6, [0.0] * 6), 1e-3, DT) > 0.05


@pytest.mark.parametrize(('f_n', 'zeta'), [(10.0, 0.7), (12.0, 0.49), (8.0, 0.91)])
def test_the_cascade_designed_for_a_lag_steps_as_that_lag(f_n, zeta):
    """cascade_design gives the defaults' gains at 10 Hz / 0.7, and for another f_n and ζ the cascade of that lag."""
    from rths_stewart.legs import cascade_design

    p = params().stewart
    k_pos, k_vel, k_i_vel, k_i_force = cascade_design(f_n, zeta, p.m_leg, p.c_leg, p.tau_drive, p.k_force)
    if (f_n, zeta) == (10.0, 0.7):
        assert np.allclose((k_pos, k_vel, k_i_vel, k_i_force), (p.k_pos, p.k_vel, p.k_i_vel, p.k_i_force), rtol=1e-15)
    legs = CascadeLegs(stewart(k_pos=k_pos, k_vel=k_vel, k_i_vel=k_i_vel, k_i_force=k_i_force), [0.0] * 6, [0.0] * 6)
    own = default = 0.0
    for k in range(5000):
        own = max(own, *(abs(length - 1e-3 * analytic_step(k * DT, f_n, zeta)) for length in legs.lengths))
        default = max(default, abs(legs.lengths[0] - 1e-3 * analytic_step(k * DT, 10.0, 0.7)))
        legs.advance([1e-3] * 6, [0.0] * 6, DT)
    assert own / 1e-3 < 0.02  # its own lag's step, behind the 0.5 ms force loop
    if (f_n, zeta) != (10.0, 0.7):
        assert default > 5 * own  # not the default lag's


def test_cascade_rejects_a_constant_load_and_saturates():
    p = params().stewart
    legs = CascadeLegs(p, [0.0] * 6, [0.0] * 6)
    for _ in range(round(2.0 / DT)):
        legs.advance([0.0] * 6, [500.0] * 6, DT)  # a 500 N load appears at t = 0
    assert max(abs(x) for x in legs.lengths) < 1e-9  # the integrators carry it: back at the setpoint
    assert legs.drive_forces() == pytest.approx([500.0] * 6, rel=1e-6)
    # a step the drive cannot follow: its force stays within ±F_max and the leg arrives late but arrives
    legs = CascadeLegs(p, [0.0] * 6, [0.0] * 6)
    peak, reached = 0.0, None
    for k in range(round(3.0 / DT)):
        legs.advance([0.05] * 6, [2500.0] * 6, DT)
        peak = max(peak, *(abs(f) for f in legs.forces))
        if reached is None and legs.lengths[0] > 0.9 * 0.05:
            reached = k * DT
    assert peak <= p.f_drive_max
    assert peak > 0.99 * p.f_drive_max  # it did saturate (the drive approaches its limit as a first-order lag)
    assert reached is not None
    assert reached > 0.2  # the unsaturated lag reaches 90 % in some 0.06 s
    assert legs.lengths[0] == pytest.approx(0.05, abs=1e-6)


def cartesian_step_error(servo: str, dof: int, height: float, seconds: float = 0.5) -> float:
    """Largest deviation, any DoF, of the platform twin's executed IP from the Cartesian twin's, per unit step."""
    q_1 = tuple(q + (height if i == dof else 0.0) for i, q in enumerate(Q_0))
    platform = PlatformTwin(stewart(servo=servo), Q_0)
    cartesian = TransferSystem(params().transfer, Q_0)
    platform.command(platform.setpoints_of(q_1))  # type: ignore[arg-type]
    worst = 0.0
    moved = 0.0
    for _ in range(round(seconds / DT)):
        platform.resolve()
        executed, _, out_of_plane = platform.executed()
        cartesian.command(q_1)  # type: ignore[arg-type]
        expected = cartesian.output()
        worst = max(worst, *(abs(a - b) for a, b in zip(executed, expected, strict=True)))
        moved = max(moved, abs(executed[dof] - Q_0[dof]))
        assert max(abs(v) for v in out_of_plane) < 1e-12  # a planar command stays in the plane
        platform.advance([0.0] * 6, DT)
        cartesian.advance(DT)
    assert moved > 0.9 * height
    return worst / height


@pytest.mark.parametrize(('dof', 'height'), [(0, 1e-3), (1, 1e-3), (2, 0.01)])
def test_platform_twin_against_the_cartesian_twin(dof: int, height: float):
    """Identical lag legs are, to first order, the Cartesian lag of §7: a small step agrees within 2 % of it."""
    assert cartesian_step_error('lag', dof, height) < 0.02


@pytest.mark.parametrize('dof', [0, 1, 2])
def test_cascade_platform_close_to_the_cartesian_twin(dof: int):
    assert cartesian_step_error('cascade', dof, 1e-3 if dof < 2 else 0.01) < 0.02


def test_executed_rate_is_the_pose_s_derivative():
    """The planar rate from J⁻¹·L̇ through the mount matches the executed pose's own differences."""
    platform = PlatformTwin(stewart(), Q_0)
    platform.command(platform.setpoints_of((Q_0[0] + 2e-3, Q_0[1] - 1e-3, Q_0[2] + 0.02)))
    history = []
    for _ in range(400):
        platform.resolve()
        history.append(platform.executed())
        platform.advance([0.0] * 6, DT)
    for k in range(100, 399):
        (q_next, _, _), (q_now, rate, _) = history[k + 1], history[k]
        forward = [(a - b) / DT for a, b in zip(q_next, q_now, strict=True)]
        # forward Euler moves the legs by ΔT·L̇ exactly: the pose's difference is the rate to second order
        assert forward == pytest.approx(rate, rel=2e-3, abs=1e-6)


def test_a_start_pose_the_platform_cannot_reach_is_refused():
    with pytest.raises(WorkspaceError) as refused:
        PlatformTwin(stewart(), (Q_0[0], Q_0[1] - 0.2, Q_0[2]))  # 0.2 m higher: the legs cannot shorten that far
    assert 1 <= refused.value.leg <= 6
    with pytest.raises(SingularPoseError):
        PlatformTwin(stewart(cond_max=10.0), Q_0)  # a bound below the home pose's own condition
    twin = PlatformTwin(stewart(), Q_0)
    with pytest.raises(WorkspaceError):
        twin.setpoints_of((Q_0[0] + 0.3, Q_0[1], Q_0[2]))


def test_the_platform_twist_solves_the_leg_rates_to_rounding():
    """J·twist = L̇ at every sample of a long move, with J at the resolved pose (J itself is checked by differences)."""
    platform = PlatformTwin(stewart(), Q_0)
    platform.command(platform.setpoints_of((Q_0[0] + 0.01, Q_0[1] - 0.01, Q_0[2] + 0.1)))
    worst = 0.0
    for _ in range(3000):
        platform.advance([0.0] * 6, DT)
        platform.resolve(DT)
        platform.executed()
        rates = np.array(platform.legs.rates)
        jac = np.array(platform.kinematics.jacobian(platform.solution.pose))
        worst = max(worst, float(np.max(np.abs(jac @ np.array(platform.twist()) - rates)) / np.max(np.abs(rates))))
    assert worst < 1e-13


@pytest.mark.parametrize('servo', ['lag', 'cascade'])
def test_the_legs_get_their_setpoints_delay_samples_late(servo):
    """stewart.delay = n: the rig twin's legs move as the undelayed twin's, n samples later (the lag exactly)."""
    from rths_common.planar import through_pose_codec
    from rths_num.interface import interface_pose
    from rths_stewart.rig import Driver
    from rths_stewart.rig_twin import RigTwin

    n = 7
    plain = scenario('npc', 'run.rig=stewart', f'stewart.servo={servo}')
    late = scenario('npc', 'run.rig=stewart', f'stewart.servo={servo}', f'stewart.delay={n}')
    num = plain.num
    start = Driver(plain, through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r))).solution.lengths
    twins = RigTwin(plain, start), RigTwin(late, start)
    legs: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
    for _ in range(40):
        for twin, seen in zip(twins, legs, strict=True):
            twin.step([v + 1e-3 for v in start], 1)
            seen.append(np.array(twin.legs()))
    assert all(np.array_equal(legs[1][k], legs[1][0]) for k in range(n))  # still at rest while the step is on its way
    assert not np.array_equal(legs[0][n], legs[0][0])
    shifted = np.abs(np.array(legs[1][n:]) - np.array(legs[0][:-n])).max()
    if servo == 'lag':
        assert shifted == 0.0
    else:  # the cascade's legs carry the specimen's loads, which move with the platform: nearly, not exactly
        assert shifted < 1e-2 * 1e-3
