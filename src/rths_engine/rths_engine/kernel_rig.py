"""The fast engine's kernel of the rig's loop: num, the Stewart driver on its sim backend, NPC (docs/MODEL.md §13).

The blocks are those of `rths_common.step.contract` with ``rig``: the disc gives q_IP(t_j); the
driver (`rths_stewart.rig.StewartRig`) resolves the rig's measurement into q'_IP and F_m (FK by
the chord variant, the wrench chain), the supervisor (`rths_safety.supervisor`) checks it, and
its step checks the command, writes the legs' setpoints (IK, the stroke) and lets the virtual rig
(`rths_stewart.rig_twin.RigTwin`: leg servos, FK of the legs, the specimen at every sample) run
N samples; NPC closes the loop. With a compensator (docs/MODEL.md §14) the driver sends and
checks the compensated planar command c(t_j) where it sent q_IP(t_j) (`rths_comp.compensation`,
the functions `rths_comp.Compensator` calls), ATS identifying from c(t_j) and the resolved q'_IP(t_j).
As `rths_engine.kernel`, it holds the states and the order and calls the physics modules'
functions: its own arithmetic is integer bookkeeping. A run equals the scalar engine's bit for
bit, and ends where it does: a divergence, the supervisor's hold or abort, or a refusal (a leg
beyond its stroke, a kinematics fault), returned as an outcome.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from rths_common.euler import body_step, sample_time
from rths_common.planar import through_pose_codec
from rths_common.rates import backward_difference
from rths_common.step import state_within
from rths_comp.compensation import comp_start, compensate, identify
from rths_exp.twin import specimen
from rths_npc.npc import npc_channel_step, npc_feedback
from rths_num.disc import disc_preloads, disc_step
from rths_num.excitation import excitation
from rths_num.interface import interface_pose
from rths_safety.account import ACCOUNT_SLOTS, account_check
from rths_safety.supervisor import rig_values, workspace_values, worst_limit
from rths_stewart.frames import ip_rotation_of, planar_pose_of, planar_rate_of, platform_pose_of, sensor_wrench
from rths_stewart.kinematics import forward_kinematics, ik_lengths, lengths_jacobian, stroke_violation
from rths_stewart.legs import legs_cascade_step, legs_lag_step
from rths_stewart.matrix6 import gauss_jordan
from rths_stewart.measured import interpreted, leg_speeds, measurement_age, predicted_pose
from rths_stewart.platform import refined_twist, twist_start
from rths_stewart.rig_twin import leg_loads

if TYPE_CHECKING:
    import numpy as np
    import numpy.typing as npt

    Array = npt.NDArray[np.float64]

RigRun = tuple[float, float, float, int, int, int, bool, bool, bool, int, bool, int]
"""(ΔT, T_x, state bound, N, steps, T_x in ns, NPC on, supervisor on, cascade servo, FK fresh every, compensated,
the legs' setpoints' delay in samples)."""
RigModels = tuple[Any, ...]
"""The excitation's, the disc's, the specimen's, the NPC channels' and the compensator's constants per DoF
(`rths_engine.fast.constants`)."""
RigConstants = tuple[Any, ...]
"""The rig's geometry, kinematics, mount, wrench chain, servo and supervisor constants (`rths_engine.fast_rig`)."""
RigStart = tuple[Any, ...]
"""The blocks' states after they were built (`rths_engine.fast_rig.rig_setup`)."""
COMPLETED, DIVERGED, STOPPED, REFUSED_STROKE, FAULT_DRIVER, FAULT_TWIN = 0, 1, 2, 3, 4, 5
"""How a run ended: every exchange; a state beyond the bound; the supervisor's hold or abort; a command beyond a
leg's stroke; the driver's FK of the measured legs failed (an abort); the virtual rig's FK failed (an abort)."""
RIG_CHECKED, COMMAND_CHECKED = 24, 3
"""The limits a measurement is checked on (`rths_safety.supervisor.rig_values`), and a command."""
SERVO_AT, ACCOUNT_AT = 5, 35
"""Where ``out`` holds the legs' servo state (lag: 6 lengths, then 6 rates; cascade: 6 legs of 5 each) and the
supervisor's account (`rths_safety.account`, the rig's limits then the command's)."""
OUT_SIZE = ACCOUNT_AT + ACCOUNT_SLOTS * (RIG_CHECKED + COMMAND_CHECKED)
"""An ``out`` that gets the servo's end and the supervisor's account (a shorter one gets neither)."""


def run_rig_kernel(run: RigRun, k: RigModels, rig: RigConstants, s: RigStart, rec: Array, out: Array,
                   feedforward: Array, late: Array) -> tuple[int, int, int, int]:
    """One run; rec[c, j] gets value c of the rig's row (`rths_engine.fast_rig.rig_topics`) at exchange j.

    ``feedforward`` is ILC's correction u(j) per exchange (x, y, φ), one row of zeros for another method.
    ``late`` is the legs' delay line (``stewart.delay`` + 1 rows of six, every row the start's setpoints):
    the servo gets at sample m the setpoints written at m − delay.

    Returns (exchanges written, outcome, its sample, its detail: the limit's index for `STOPPED` (its
    level in out[0], value in out[1]), the leg for `REFUSED_STROKE` (its length in out[1]), the FK outcome
    of a fault); out[2:5] the command of the exchange that stopped. An ``out`` of `OUT_SIZE` also gets
    the legs' servo state as the last exchange written found it from `SERVO_AT` (where a ramp home after
    the loop starts) and, with the supervisor on, its account of every check from `ACCOUNT_AT` (given
    initialised as `rths_safety.account.account_check` says).
    """
    dt, t_x, bound, n_x, steps, exchange_ns, npc_on, safety_on, cascade, fresh_every, comp_on, delay = run
    exc_k, disc_k, spec_k, npc_k, comp_k = k
    (a, b, tol, iterations, cond_max, lows, highs, t_wb, d_ip, offset_t, p_mount, offset, d_s_ip, weight, tare,
     lag_k, cascade_k, home, q_start, rig_limits, command_limits) = rig
    (disc, beam, contacts, acc, f_ip, f_heel, f_toe, loads, commanded, lag_legs, cascade_legs, twin_solution,
     twin_jac, twist, driver_solution, before, setpoints, legs, sensor, t_ns) = s
    t_pose, t_jac, t_inverse, t_condition, _ = twin_solution
    d_pose, d_jac, d_inverse, d_condition, d_iterations = driver_solution
    heel_in, heel_sticking, heel_x_0, toe_in, toe_sticking, toe_x_0 = contacts
    legs_before, t_before, since_fresh, warnings, sample = legs, t_ns, 0, 0, 0
    npc_x = npc_y = npc_phi = (0.0, 0.0, 0.0, 0.0)
    f_0 = (0.0, 0.0, 0.0)
    last_exchange = steps // n_x
    last_ip = last_actual = q_actual = f_m = f_npc = q_ip_rx = f_0
    level, index, lengths, length = 0, -1, legs, late.shape[0]
    keeps = out.shape[0] >= OUT_SIZE
    accounts = keeps and safety_on
    comp_x, comp_y, comp_phi = (comp_start(q_start[0], comp_k[0]), comp_start(q_start[1], comp_k[1]),
                                comp_start(q_start[2], comp_k[2]))
    for j in range(last_exchange + 1):
        k_j = j * n_x
        if keeps:  # the servo as the exchanges before left it: where a ramp home would start
            for leg in range(6):
                if cascade:
                    for c in range(5):
                        out[SERVO_AT + 5 * leg + c] = cascade_legs[leg][c]
                else:
                    out[SERVO_AT + leg], out[SERVO_AT + 6 + leg] = lag_legs[0][leg], lag_legs[1][leg]
        if j == 0 and not state_within(disc[0], disc[1], disc[2], disc[3], disc[4], disc[5], bound):
            return 0, DIVERGED, 0, 0
        # num: q_IP(t_j) and the disc's pose
        q_ip = interface_pose(disc[0], disc[1], disc[2], disc_k[2])
        q_ip_rx = through_pose_codec(q_ip)
        # rig: the measurement resolved (FK from the last solution, its J⁻¹ lent unless due afresh), then checked
        fresh = since_fresh >= fresh_every - 1
        fk, pose, jac, inverse, condition, fk_iterations, _, evaluated = forward_kinematics(
            legs, predicted_pose(d_pose, before), d_jac, d_inverse, d_condition, not fresh, 1e-3, tol, iterations,
            cond_max, a, b)
        if fresh or evaluated:
            since_fresh = 0
        else:
            since_fresh += 1
        if fk != 0:
            return j, FAULT_DRIVER, k_j, fk
        before, d_pose, d_jac, d_inverse, d_condition, d_iterations = d_pose, pose, jac, inverse, condition, \
            fk_iterations
        q_actual, f_m, forces, residuals = interpreted(pose, inverse, sensor, tare, t_wb, d_ip, offset_t, d_s_ip,
                                                       weight)
        speeds = leg_speeds(legs, legs_before, t_x)
        legs_before = legs
        age, t_m, seen, data_age = measurement_age(j, exchange_ns, t_ns, t_before, 0)  # sim backend: stepped, no age
        t_before = t_ns
        if safety_on:
            checked = rig_values(q_actual, q_start, f_m, legs, home, speeds, forces, data_age)
            level, index, found = worst_limit(checked, rig_limits[0], rig_limits[1], rig_limits[2])
            warnings += found
            if accounts:
                account_check(checked, rig_limits[0], rig_limits[1], rig_limits[2], out, ACCOUNT_AT, j)
            if level >= 2:
                out[0], out[1] = level, checked[index]
        q_actual_rx = through_pose_codec(q_actual)
        cmd = q_ip_rx  # the planar command the rig sends: q_IP, or c of the compensator (docs/MODEL.md §14)
        if comp_on:  # c(t_j), then ATS: the pair (c(t_j), q'_IP(t_j)) into its sums
            f_j = j if j < feedforward.shape[0] else feedforward.shape[0] - 1
            c_x, comp_x = compensate(q_ip_rx[0], feedforward[f_j, 0], comp_x, comp_k[0])
            c_y, comp_y = compensate(q_ip_rx[1], feedforward[f_j, 1], comp_y, comp_k[1])
            c_phi, comp_phi = compensate(q_ip_rx[2], feedforward[f_j, 2], comp_phi, comp_k[2])
            cmd = (c_x, c_y, c_phi)
            t_j = sample_time(j, t_x)
            comp_x = identify(cmd[0], q_actual[0], t_j, comp_x, comp_k[0])
            comp_y = identify(cmd[1], q_actual[1], t_j, comp_y, comp_k[1])
            comp_phi = identify(cmd[2], q_actual[2], t_j, comp_phi, comp_k[2])
        # npc: F_m^NPC(t_j)
        f_npc = npc_feedback(f_m, npc_x[2], npc_y[2], npc_phi[2]) if npc_on else f_m
        disc_pose, beam_pose = (disc[0], disc[1], disc[2]), (beam[0], beam[1], beam[2])
        supervised = (float(level), float(warnings), float(d_iterations))
        npc_out = (npc_x[2], npc_y[2], npc_phi[2], npc_x[3], npc_y[3], npc_phi[3])
        row = (q_ip + disc_pose + q_actual + f_m + beam_pose + f_heel + f_toe + setpoints + legs + forces + supervised
               + residuals + (age, t_m, seen))
        for c in range(len(row)):
            rec[c, j] = row[c]
        at = len(row)
        if comp_on:  # ip/compensated, the rig's last topic
            rec[at, j], rec[at + 1, j], rec[at + 2, j] = cmd[0], cmd[1], cmd[2]
            at += 3
        tail = f_npc + npc_out
        for c in range(len(tail)):
            rec[at + c, j] = tail[c]
        if j == last_exchange:
            break
        # num's step: N samples with F_m^NPC(t_j) held, the preloads at j = 0
        if j == 0:
            f_0 = disc_preloads(disc[0], disc[1], disc[2], disc[3], disc[4], disc[5],
                                excitation(exc_k, sample_time(0, dt)), f_npc, disc_k)
        diverged = -1
        for i in range(k_j, k_j + n_x):
            exc = excitation(exc_k, sample_time(i, dt))
            disc = disc_step(disc[0], disc[1], disc[2], disc[3], disc[4], disc[5], f_0, exc, f_npc, dt, disc_k)
            if not state_within(disc[0], disc[1], disc[2], disc[3], disc[4], disc[5], bound):
                diverged = i + 1
                break
        # rig's step: a stopping verdict of t_j stops; else the command checked, its setpoints written
        out[2], out[3], out[4] = cmd[0], cmd[1], cmd[2]
        if level >= 2:
            return j + 1, STOPPED, k_j, index
        if safety_on:
            commanded_at = workspace_values(cmd, q_start)
            level, index, found = worst_limit(commanded_at, command_limits[0], command_limits[1], command_limits[2])
            warnings += found
            if accounts:
                account_check(commanded_at, command_limits[0], command_limits[1], command_limits[2], out,
                              ACCOUNT_AT + ACCOUNT_SLOTS * RIG_CHECKED, j)
            if level >= 2:
                out[0], out[1] = level, commanded_at[index]
                return j + 1, STOPPED, k_j, RIG_CHECKED + index
        setpoints = ik_lengths(platform_pose_of(cmd, p_mount, offset, d_ip), a, b)
        leg = stroke_violation(setpoints, lows, highs)
        if leg:
            out[1] = setpoints[leg - 1]
            return (j + 1, DIVERGED, diverged, 0) if diverged >= 0 else (j + 1, REFUSED_STROKE, k_j, leg)
        for _ in range(n_x):  # the virtual rig: legs, beam, FK of the legs and the specimen, sample by sample
            slot, due = sample % length, (sample - delay) % length
            late[slot, 0], late[slot, 1], late[slot, 2] = setpoints[0], setpoints[1], setpoints[2]
            late[slot, 3], late[slot, 4], late[slot, 5] = setpoints[3], setpoints[4], setpoints[5]
            commanded = (late[due, 0], late[due, 1], late[due, 2], late[due, 3], late[due, 4], late[due, 5])
            if cascade:
                cascade_legs = legs_cascade_step(cascade_legs, commanded, loads, cascade_k, dt)
                lengths = (cascade_legs[0][0], cascade_legs[1][0], cascade_legs[2][0], cascade_legs[3][0],
                           cascade_legs[4][0], cascade_legs[5][0])
                rates = (cascade_legs[0][1], cascade_legs[1][1], cascade_legs[2][1], cascade_legs[3][1],
                         cascade_legs[4][1], cascade_legs[5][1])
            else:
                lag_legs = legs_lag_step(lag_legs[0], lag_legs[1], commanded, lag_k[0], lag_k[1], dt)
                lengths, rates = lag_legs
            beam = body_step(beam[0], beam[1], beam[2], beam[3], beam[4], beam[5], acc, dt)
            sample += 1
            if not state_within(beam[0], beam[1], beam[2], beam[3], beam[4], beam[5], bound):
                if diverged < 0 or sample < diverged:
                    diverged = sample
                break
            fk, t_pose, t_jac, t_inverse, t_condition, _, _, _ = forward_kinematics(
                lengths, twist_start(t_pose, twist, dt), t_jac, t_inverse, t_condition, True, 1e-5, tol, iterations,
                cond_max, a, b)
            if fk != 0:
                return j + 1, FAULT_TWIN, sample, fk
            q_now, _ = planar_pose_of(t_pose, t_wb, d_ip, offset_t)
            _, twin_jac, short = lengths_jacobian(t_pose, a, b)  # the twist's J, at the resolved pose itself
            if short:
                return j + 1, FAULT_TWIN, sample, 1
            twist, converged = refined_twist(rates, twin_jac, t_inverse)
            if not converged:  # J⁻¹ has grown stale: inverted anew at the pose
                t_inverse, t_condition, regular = gauss_jordan(twin_jac)
                if not regular or not t_condition <= cond_max:
                    return j + 1, FAULT_TWIN, sample, 2
                twist = refined_twist(rates, twin_jac, t_inverse)[0]
            rate = planar_rate_of(t_pose, twist, d_ip)
            (f_ip, acc, heel_in, heel_sticking, heel_x_0, f_heel, toe_in, toe_sticking, toe_x_0, f_toe) = specimen(
                q_now, rate, beam[0], beam[1], beam[2], beam[3], beam[4], beam[5], heel_in, heel_sticking, heel_x_0,
                toe_in, toe_sticking, toe_x_0, spec_k)
            if cascade:
                loads = leg_loads(t_pose, weight, f_ip, d_ip, twin_jac, t_inverse)
        if diverged >= 0:
            return j + 1, DIVERGED, diverged, 0
        legs = lengths
        sensor = sensor_wrench(ip_rotation_of(t_pose), f_ip, weight, d_s_ip)
        t_ns = j * exchange_ns + exchange_ns
        # npc's step: its filters by T_x with the decoded poses of t_j (the first against themselves)
        if j == 0:
            last_ip, last_actual = q_ip_rx, q_actual_rx
        if npc_on:
            z_ip = backward_difference(q_ip_rx, last_ip, t_x)
            z_actual = backward_difference(q_actual_rx, last_actual, t_x)
            npc_x = npc_channel_step(npc_x[0], npc_x[1], npc_x[2], npc_x[3], z_ip[0], z_actual[0], f_m[0], f_npc[0],
                                     npc_k[0])
            npc_y = npc_channel_step(npc_y[0], npc_y[1], npc_y[2], npc_y[3], z_ip[1], z_actual[1], f_m[1], f_npc[1],
                                     npc_k[1])
            npc_phi = npc_channel_step(npc_phi[0], npc_phi[1], npc_phi[2], npc_phi[3], z_ip[2], z_actual[2], f_m[2],
                                       f_npc[2], npc_k[2])
        last_ip, last_actual = q_ip_rx, q_actual_rx
    return last_exchange + 1, COMPLETED, -1, 0
