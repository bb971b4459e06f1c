"""The driver's computation per exchange compiled: FK of the measured legs, the transforms, the setpoints (§13).

The same physics functions as `rths_stewart.rig.Driver` calls (`forward_kinematics` from the
predicted pose with the last J⁻¹ lent, `interpreted`, `platform_pose_of`, `ik_lengths`,
`stroke_violation`; docs/MODEL.md §13, §12), in its order, compiled by `rths_common.compiled`:
the values are the objects' to the bit, some microseconds an exchange instead of some tens. The
driver's state between exchanges is one `array.array` of doubles (tuples cost more to pass into
numba than the work). An FK that does not converge, or a command beyond a leg's stroke, is run
again by the objects, which raise the error that names it, from the same state.
"""

from __future__ import annotations

import threading
from array import array
from collections.abc import Callable
from functools import cache
from typing import cast

from rths_common.params import Parameters
from rths_common.planar import Pose2
from rths_stewart.backends.base import Measurement
from rths_stewart.driver import FRESH_EVERY, Driver
from rths_stewart.frames import platform_pose_of
from rths_stewart.kinematics import Solution, forward_kinematics, ik_lengths, stroke_violation
from rths_stewart.measured import Interpreted, interpreted, predicted_pose
from rths_stewart.spatial import Pose3
from rths_stewart.twin_state import joints_at, matrix6_at, put, put_matrix6, six_at, three_at

LEGS, SENSOR, POSE, JAC, INVERSE, CONDITION, ITERATIONS, BEFORE, SINCE_FRESH = 0, 6, 12, 24, 60, 96, 97, 98, 110
Q_ACTUAL, F_MEASURED, FORCES, RESIDUALS, SETPOINTS = 111, 114, 117, 123, 129
STATE_SIZE = 135
"""The state array: the measurement's legs and sensor reading, the last solution (pose, J, J⁻¹, κ₁, iterations),
the pose before it, the exchanges since J was evaluated; then what an exchange gives (q'_IP, F_m, the leg forces,
the residuals) and the setpoints of the last command."""
CONSTANTS_SIZE = 90
"""The constants array: the joints a and b, FK's tolerance, iterations, condition bound and `FRESH_EVERY`, the tare's
offset, the mount's R_WB, d_IP and offset, the sensor's distance from the IP, the adaptor's weight, the mount's
p_mount and offset rotation, the legs' strokes (low, high)."""


def _pose_at(x: array[float], i: int) -> Pose3:
    return (three_at(x, i), (x[i + 3], x[i + 4], x[i + 5], x[i + 6], x[i + 7], x[i + 8], x[i + 9], x[i + 10],
                             x[i + 11]))


def _put_pose(x: array[float], i: int, pose: Pose3) -> None:
    put(x, i, pose[0])
    put(x, i + 3, pose[1])


def driver_give(x: array[float], k: array[float]) -> int:
    """FK of the legs in ``x`` from its last solution, then the transforms, into ``x``: FK's outcome (0: done).

    `Driver.resolve` then `Driver.transform`: J evaluated anew (not lent) at least every `FRESH_EVERY`
    exchanges. On another outcome ``x`` is as it was (the objects run it again and raise).
    """
    a, b, tol, iterations, cond_max, fresh_every = joints_at(k, 0), joints_at(k, 18), k[36], int(k[37]), k[38], k[39]
    legs, pose, before, since = six_at(x, LEGS), _pose_at(x, POSE), _pose_at(x, BEFORE), x[SINCE_FRESH]
    fresh = since >= fresh_every - 1
    fk, solved, jac, inverse, condition, fk_iterations, _, evaluated = forward_kinematics(
        legs, predicted_pose(pose, before), matrix6_at(x, JAC), matrix6_at(x, INVERSE), x[CONDITION], not fresh,
        1e-3, tol, iterations, cond_max, a, b)
    if fk != 0:
        return fk
    x[SINCE_FRESH] = 0.0 if fresh or evaluated else since + 1.0
    _put_pose(x, BEFORE, pose)
    _put_pose(x, POSE, solved)
    put_matrix6(x, JAC, jac)
    put_matrix6(x, INVERSE, inverse)
    x[CONDITION], x[ITERATIONS] = condition, fk_iterations
    q_actual, f_measured, forces, residuals = interpreted(solved, inverse, six_at(x, SENSOR), six_at(k, 40),
                                                          three_at(k, 46), k[49], nine_at(k, 50), k[59],
                                                          six_at(k, 60))
    put(x, Q_ACTUAL, q_actual)
    put(x, F_MEASURED, f_measured)
    put(x, FORCES, forces)
    put(x, RESIDUALS, residuals)
    return 0


def nine_at(c: array[float], i: int) -> tuple[float, float, float, float, float, float, float, float,
                                                            float]:
    """The nine entries of a rotation matrix (row by row) at ``c[i]``."""
    return (c[i], c[i + 1], c[i + 2], c[i + 3], c[i + 4], c[i + 5], c[i + 6], c[i + 7], c[i + 8])


def driver_setpoints(q_x: float, q_y: float, q_phi: float, x: array[float], k: array[float]) -> int:
    """`Driver.setpoints` into ``x``: mount, IK; the first leg beyond its stroke (1–6), 0 for none."""
    lengths = ik_lengths(platform_pose_of((q_x, q_y, q_phi), three_at(k, 66), nine_at(k, 69), k[49]),
                         joints_at(k, 0), joints_at(k, 18))
    put(x, SETPOINTS, lengths)
    return stroke_violation(lengths, six_at(k, 78), six_at(k, 84))


_LOADING = threading.Lock()
"""One thread at a time loads the compiled functions (the driver preloads them in a thread while its node starts)."""


@cache
def compiled_driver() -> tuple[Callable[..., int], Callable[..., int]]:
    """`driver_give` and `driver_setpoints` compiled with their callees, cached on disk under their digests.

    numba is imported here, on first use (some tenths of a second).
    """
    from rths_common.compiled import compiled  # noqa: PLC0415 - numba's import on first use

    with _LOADING:
        return (cast(Callable[..., int], compiled(driver_give, cache=True, inline=False)),
                cast(Callable[..., int], compiled(driver_setpoints, cache=True, inline=False)))


def load_compiled_driver() -> None:
    """Load (or compile, where numba's cache lacks them) the compiled functions now, before a loop waits on them."""
    give, setpoints = compiled_driver()
    x, k = array('d', bytes(8 * STATE_SIZE)), array('d', bytes(8 * CONSTANTS_SIZE))
    k[37], k[39] = 0.0, 1.0  # no iteration: FK stops at once, nothing evaluated
    give(x, k)
    setpoints(0.0, 0.0, 0.0, x, k)


_FAULT: list[str | None] = []
"""`compiled_driver_fault`'s answer, once found."""
_FAULT_LOCK = threading.Lock()


def compiled_driver_fault() -> str | None:
    """Why the compiled functions cannot run in this process (numba failed to load or compile them), or None.

    Loaded once per process, the first caller's thread doing it (`stewart_driver` preloads in a thread).
    """
    with _FAULT_LOCK:
        if not _FAULT:
            try:
                load_compiled_driver()
                _FAULT.append(None)
            except Exception as err:  # noqa: BLE001 - whatever numba raised: the objects run, the summary says so
                _FAULT.append(f'{type(err).__name__}: {err}')
        return _FAULT[0]


def _flat(values: object, out: list[float]) -> list[float]:
    if isinstance(values, tuple):
        for value in values:
            _flat(value, out)
    else:
        out.append(float(values))  # type: ignore[arg-type]  # a number
    return out


class CompiledDriver:
    """`rths_stewart.rig.Driver` with its two per-exchange calls compiled; the objects (``objects``) behind it.

    Between exchanges the state is in an array the compiled functions advance; `solution` and
    `before` bring the objects up to it where asked for. The tare and a fault go through the objects.
    """

    __slots__ = ('objects', 'kinematics', 'mount', 'chain', 'tare', '_x', '_k', '_packed', '_give', '_setpoints')

    def __init__(self, params: Parameters, q_ip_0: Pose2) -> None:
        self.objects = o = Driver(params, q_ip_0)
        self.kinematics, self.mount, self.chain, self.tare = o.kinematics, o.mount, o.chain, o.tare
        self._give, self._setpoints = compiled_driver()
        self._x = array('d', bytes(8 * STATE_SIZE))
        self._k = array('d', bytes(8 * CONSTANTS_SIZE))
        self._packed = False
        """The state is in `_x` (the compiled functions' last); else the objects hold it."""
        self._constants()

    def _constants(self) -> None:
        kinematics, mount, chain = self.kinematics, self.mount, self.chain
        flat = _flat((kinematics.joints, kinematics.tol, kinematics.iterations, kinematics.cond_max, FRESH_EVERY,
                      self.tare.offset, mount.world_of_base[0], mount.d_ip, mount.offset_t, chain.d_s_ip,
                      chain.weight, mount.base_of_world[0], mount.offset, kinematics.lows, kinematics.highs), [])
        if len(flat) != CONSTANTS_SIZE:
            raise ValueError(f'the compiled driver\'s constants are {len(flat)} numbers, not {CONSTANTS_SIZE}')
        self._k[:] = array('d', flat)

    def _pack(self) -> None:
        """The objects' state into the array (the tare's offset into the constants)."""
        o, x = self.objects, self._x
        self._constants()
        s = o.solution
        _put_pose(x, POSE, s.pose)
        put_matrix6(x, JAC, s.jacobian)
        put_matrix6(x, INVERSE, s.inverse)
        x[CONDITION], x[ITERATIONS] = s.condition, s.iterations
        _put_pose(x, BEFORE, o.before)
        x[SINCE_FRESH] = o.since_fresh
        self._packed = True

    def _unpack(self) -> None:
        """The objects brought up to the array's state (they hold it again until the next exchange)."""
        if not self._packed:
            return
        self._packed = False
        x = self._x
        solution = Solution(_pose_at(x, POSE), six_at(x, LEGS), matrix6_at(x, JAC), matrix6_at(x, INVERSE),
                            x[CONDITION], int(x[ITERATIONS]))
        self.objects.restore(solution, _pose_at(x, BEFORE), int(x[SINCE_FRESH]))

    @property
    def solution(self) -> Solution:
        """The last solution (`Driver.solution`)."""
        self._unpack()
        return self.objects.solution

    @property
    def before(self) -> Pose3:
        """The pose of the exchange before the last (`Driver.before`)."""
        self._unpack()
        return self.objects.before

    @property
    def iterations(self) -> int:
        """FK's iterations of the last solution."""
        return int(self._x[ITERATIONS]) if self._packed else self.objects.solution.iterations

    def setpoints(self, q_ip: Pose2) -> tuple[float, ...]:
        """`Driver.setpoints`, compiled; a leg beyond its stroke raises `WorkspaceError` naming it."""
        x = self._x
        leg = self._setpoints(float(q_ip[0]), float(q_ip[1]), float(q_ip[2]), x, self._k)
        lengths = (x[SETPOINTS], x[SETPOINTS + 1], x[SETPOINTS + 2], x[SETPOINTS + 3], x[SETPOINTS + 4],
                   x[SETPOINTS + 5])
        if leg:
            self.kinematics.check_stroke(lengths)  # raises, naming the leg
        return lengths

    def take_tare(self, reading: Measurement) -> None:
        """`Driver.take_tare`, by the objects."""
        self._unpack()
        self.objects.take_tare(reading)

    def interpret(self, m: Measurement) -> Interpreted:
        """`Driver.interpret`, compiled; an FK that fails runs again by the objects, which raise naming it."""
        if not self._packed:
            self._pack()
        x, legs, r = self._x, m.legs, m.sensor
        x[0], x[1], x[2], x[3], x[4], x[5] = legs[0], legs[1], legs[2], legs[3], legs[4], legs[5]
        x[6], x[7], x[8], x[9], x[10], x[11] = r[0], r[1], r[2], r[3], r[4], r[5]
        if self._give(x, self._k) != 0:
            self._unpack()
            return self.objects.interpret(m)  # the same FK from the same state: it raises
        return ((x[111], x[112], x[113]), (x[114], x[115], x[116]),
                (x[117], x[118], x[119], x[120], x[121], x[122]), (x[123], x[124], x[125], x[126], x[127], x[128]))


def driver_of(params: Parameters, q_ip_0: Pose2) -> tuple[Driver | CompiledDriver, str | None]:
    """The driver's computation, compiled (loaded now, before a loop waits on it); the objects where it cannot be.

    Also why not compiled (None: compiled): the rig's report says so, the values are the same either way.
    """
    fault = compiled_driver_fault()
    return (Driver(params, q_ip_0) if fault else CompiledDriver(params, q_ip_0)), fault


__all__ = ['CompiledDriver', 'driver_give', 'driver_of', 'driver_setpoints', 'load_compiled_driver']
