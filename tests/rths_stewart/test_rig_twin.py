"""The virtual rig's compiled samples (`rig_twin.twin_samples` on `twin_state`'s array) are its objects' samples.

Two twins from the same start, one stepped compiled (`RigTwin.step`), one by its objects as the
twin stepped before it was compiled (`_step_objects`): every reading of every exchange equal to
the bit, on either servo with the setpoints' delay; the objects brought up to the compiled state
go on as the compiled twin does; a divergence raises the same error at the same sample.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

import pytest

from rths_common.errors import DivergedError
from rths_common.planar import through_pose_codec
from rths_num.interface import interface_pose
from rths_stewart.rig import Driver
from rths_stewart.rig_twin import RigTwin, compiled_samples
from rths_stewart.twin_state import constants_packed, constants_unpacked, packed, unpacked
from tests.support import scenario


def bits(values: tuple[float, ...]) -> bytes:
    return struct.pack(f'{len(values)}d', *values)


def readings(twin: RigTwin) -> bytes:
    return bits(twin.legs()) + bits(twin.sensor_reading()) + bits(twin.specimen()) + bits(twin.f_ip) + \
        bits((float(twin.sample),))


def start(*overrides: str) -> tuple[RigTwin, RigTwin, Driver, int]:
    """Two twins at rest at the npc scenario's start, its driver, and the samples per exchange."""
    params = scenario('npc', 'run.rig=stewart', *overrides)
    num = params.num
    driver = Driver(params, through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r)))
    lengths = driver.solution.lengths
    return RigTwin(params, lengths), RigTwin(params, lengths), driver, params.run.exchange_every


def commands(exchanges: int) -> list[tuple[float, float, float]]:
    """A planar command moving the IP by millimetres and milliradians, as a loop's does."""
    return [(0.002 * math.sin(30.0 * j * 1e-3), 0.001 * (1.0 - math.cos(20.0 * j * 1e-3)), 0.01 * math.sin(j * 1e-2))
            for j in range(exchanges)]


@pytest.mark.parametrize(('servo', 'extra'), [('lag', ()), ('cascade', ()),
                                              ('cascade', ('stewart.delay=3', 'run.exchange_every=2'))])
def test_the_compiled_samples_are_the_objects_samples(servo, extra):
    compiled, objects, driver, samples = start(f'stewart.servo={servo}', *extra)
    base = driver.mount.platform_pose
    for j, (x, y, phi) in enumerate(commands(400)):
        q = (0.017 + x, 0.069 + y, 0.2 + phi)
        setpoints = driver.kinematics.lengths(base(q))
        compiled.step(setpoints, samples)
        objects._step_objects(setpoints, samples)  # the twin's step as it was: its objects, sample by sample
        assert readings(compiled) == readings(objects), j
    assert len(compiled_samples().signatures) == 1  # one compiled specialisation for every servo and delay
    assert compiled.loads == objects.loads  # the objects brought up to the compiled state
    assert compiled.platform.solution.pose == objects.platform.solution.pose
    for q in commands(50):
        setpoints = driver.kinematics.lengths(base((0.017 + q[0], 0.069 + q[1], 0.2 + q[2])))
        compiled.step(setpoints, samples)  # compiled again from the objects
        objects._step_objects(setpoints, samples)
        assert readings(compiled) == readings(objects)


def test_the_state_and_the_constants_pack_to_the_bit():
    twin, _, driver, _ = start('stewart.servo=cascade', 'stewart.delay=2')
    twin.step(driver.solution.lengths, 3)  # a state of its own, not the start's
    twin._objects()
    state = twin._tuples()
    x = twin._x
    packed(state, x, twin._constants)
    assert unpacked(x) == state
    assert bits(twin.legs()) == bits(twin.platform.legs.lengths)
    assert constants_unpacked(constants_packed(twin._constants)) == twin._constants


def test_a_diverging_beam_raises_at_the_sample_the_objects_raise():
    compiled, objects, driver, _ = start()
    setpoints = driver.kinematics.lengths(driver.mount.platform_pose((0.017, 0.03, 0.2)))  # 39 mm down at once
    errors = []
    for twin, step in ((compiled, compiled.step), (objects, objects._step_objects)):
        with pytest.raises(DivergedError) as raised:
            hold(step, setpoints)
        errors.append((raised.value.sample, str(raised.value), twin.sample))
    assert errors[0] == errors[1]
    assert errors[0][0] > 1  # after samples run compiled


def hold(step: Callable[[tuple[float, ...], int], None], setpoints: tuple[float, ...]) -> None:
    """Exchanges of one sample with the setpoints held, 2 s of them at most."""
    for _ in range(20000):
        step(setpoints, 1)
