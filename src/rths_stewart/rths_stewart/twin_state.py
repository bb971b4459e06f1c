"""The virtual rig's state as one array, for `rths_stewart.rig_twin.twin_samples` compiled.

A call into numba's compiled code converts each tuple it is given or gives back, value by value:
the twin's whole state as tuples costs some tens of microseconds a call, more than a sample. As
a flat `array.array` of doubles (the flags as 0 or 1, the counts exact; a buffer, no numpy) it
costs next to nothing; `packed` and `unpacked` are index bookkeeping, compiled with the sample's
functions.
"""

from __future__ import annotations

from array import array
from collections.abc import Sequence
from typing import Any

from rths_stewart.frames import ip_rotation_of, sensor_wrench
from rths_stewart.matrix6 import Matrix6

TwinState = tuple[Any, ...]
"""(samples done, lag legs (lengths, rates), cascade legs (six of five), beam (x … φ̇), its accelerations, the contacts
(heel in, sticking, x_0, toe the same), F_m, heel's and toe's forces, the legs' loads, FK's pose, J, J⁻¹, κ₁ and
iterations, J at the pose, the twist, the setpoints the servo got last)."""
TwinConstants = tuple[Any, ...]
"""(ΔT, state bound, cascade servo, the setpoints' delay in samples, the joints a and b, FK's tolerance, iterations
and condition bound, the mount's R_WB, d_IP and offset, the adaptor's weight, the lag's and the cascade's constants,
the specimen's, the sensor's distance from the IP)."""

STATE_SIZE = 217
"""`packed`'s array: the `TwinState` (205 values), then the ideal sensor's reading in S and the legs' lengths."""
READING = 205


def six_at(x: Sequence[float], i: int) -> tuple[float, float, float, float, float, float]:
    """Six values at ``x[i]`` as a tuple (an array's slice is not a tuple in numba)."""
    return (x[i], x[i + 1], x[i + 2], x[i + 3], x[i + 4], x[i + 5])


def three_at(x: Sequence[float], i: int) -> tuple[float, float, float]:
    """Three values at ``x[i]`` as a tuple."""
    return (x[i], x[i + 1], x[i + 2])


def matrix6_at(x: Sequence[float], i: int) -> Matrix6:
    """A 6×6 matrix, row by row, at ``x[i]``."""
    return (six_at(x, i), six_at(x, i + 6), six_at(x, i + 12), six_at(x, i + 18), six_at(x, i + 24),
            six_at(x, i + 30))


def five_at(x: Sequence[float], i: int) -> tuple[float, float, float, float, float]:
    """Five values at ``x[i]`` as a tuple."""
    return (x[i], x[i + 1], x[i + 2], x[i + 3], x[i + 4])


def unpacked(x: Sequence[float]) -> TwinState:
    """The `TwinState` `packed` wrote into ``x``."""
    return (int(x[0]), (six_at(x, 1), six_at(x, 7)),
            (five_at(x, 13), five_at(x, 18), five_at(x, 23), five_at(x, 28), five_at(x, 33), five_at(x, 38)),
            six_at(x, 43), three_at(x, 49),
            (x[52] != 0.0, x[53] != 0.0, x[54], x[55] != 0.0, x[56] != 0.0, x[57]), three_at(x, 58),
            (x[61], x[62]), (x[63], x[64]), six_at(x, 65),
            (three_at(x, 71), (x[74], x[75], x[76], x[77], x[78], x[79], x[80], x[81], x[82])), matrix6_at(x, 83),
            matrix6_at(x, 119), x[155], int(x[156]), matrix6_at(x, 157), six_at(x, 193), six_at(x, 199))


def put(x: array[float], i: int, values: tuple[float, ...]) -> None:
    """``values`` into ``x`` from ``x[i]`` on."""
    for n in range(len(values)):
        x[i + n] = values[n]


def put_matrix6(x: array[float], i: int, m: Matrix6) -> None:
    """A 6×6 matrix into ``x`` from ``x[i]`` on, row by row."""
    for r in range(6):
        put(x, i + 6 * r, m[r])


def packed(s: TwinState, x: array[float], k: TwinConstants) -> None:
    """``s`` into ``x`` (`STATE_SIZE` values), then the ideal sensor's reading in S of that state and the legs."""
    (sample, lag_legs, cascade_legs, beam, acc, contacts, f_ip, f_heel, f_toe, loads, pose, jac, inverse, condition,
     iterations, at_pose, twist, commanded) = s
    x[0] = sample
    put(x, 1, lag_legs[0])
    put(x, 7, lag_legs[1])
    for leg in range(6):
        put(x, 13 + 5 * leg, cascade_legs[leg])
    put(x, 43, beam)
    put(x, 49, acc)
    x[52], x[53], x[54] = 1.0 if contacts[0] else 0.0, 1.0 if contacts[1] else 0.0, contacts[2]
    x[55], x[56], x[57] = 1.0 if contacts[3] else 0.0, 1.0 if contacts[4] else 0.0, contacts[5]
    put(x, 58, f_ip)
    put(x, 61, f_heel)
    put(x, 63, f_toe)
    put(x, 65, loads)
    put(x, 71, pose[0])
    put(x, 74, pose[1])
    put_matrix6(x, 83, jac)
    put_matrix6(x, 119, inverse)
    x[155], x[156] = condition, iterations
    put_matrix6(x, 157, at_pose)
    put(x, 193, twist)
    put(x, 199, commanded)
    put(x, READING, sensor_wrench(ip_rotation_of(pose), f_ip, k[12], k[16]))
    for leg in range(6):
        x[READING + 6 + leg] = cascade_legs[leg][0] if k[2] else lag_legs[0][leg]


CONSTANTS_SIZE = 93
"""`constants_packed`'s array: the `TwinConstants`' 93 numbers in their order."""


def constants_packed(k: TwinConstants) -> array[float]:
    """The constants as one array of doubles (the flag as 0 or 1, the counts exact), their nesting flattened."""
    flat: list[float] = []

    def add(value: object) -> None:
        if isinstance(value, tuple):
            for item in value:
                add(item)
        else:
            flat.append(float(value))  # type: ignore[arg-type]  # a number: a float, an int or a flag

    add(k)
    if len(flat) != CONSTANTS_SIZE:
        raise ValueError(f'the twin\'s constants are {len(flat)} numbers, not {CONSTANTS_SIZE}')
    return array('d', flat)


def joints_at(c: Sequence[float], i: int) -> tuple[tuple[float, float, float], ...]:
    """Six joints (x, y, z) at ``c[i]``."""
    return (three_at(c, i), three_at(c, i + 3), three_at(c, i + 6), three_at(c, i + 9), three_at(c, i + 12),
            three_at(c, i + 15))


def constants_unpacked(c: Sequence[float]) -> TwinConstants:
    """The `TwinConstants` `constants_packed` flattened into ``c``."""
    return (c[0], c[1], c[2] != 0.0, int(c[3]), joints_at(c, 4), joints_at(c, 22), c[40], int(c[41]), c[42],
            three_at(c, 43), c[46], (c[47], c[48], c[49], c[50], c[51], c[52], c[53], c[54], c[55]), six_at(c, 56),
            (c[62], c[63]), (c[64], c[65], c[66], c[67], c[68], c[69], c[70], c[71], c[72]),
            ((c[73], c[74], c[75], c[76], c[77]), (c[78], c[79], c[80], c[81], c[82], c[83], c[84]),
             (c[85], c[86], c[87], c[88], c[89], c[90], c[91])), c[92])
