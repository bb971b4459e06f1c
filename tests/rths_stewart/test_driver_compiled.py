"""The driver's compiled exchange (`rths_stewart.driver_compiled`) is its objects' exchange (`rths_stewart.driver`).

Two drivers on the same measurements of the virtual rig under a moving command, one compiled, one
by its objects: every setpoint, q'_IP, F_m, leg force, residual and FK's iterations equal to the
bit, and the state brought back to the objects is theirs; an FK that fails and a command beyond a
leg's stroke raise the objects' errors, word for word; where the compiled driver cannot load, the
rig runs the objects and its report says so.
"""

from __future__ import annotations

import math
import struct

import pytest

from rths_common.planar import through_pose_codec
from rths_common.topics import IP_COMMAND
from rths_num.interface import interface_pose
from rths_stewart import driver_compiled
from rths_stewart.backends.base import Measurement, Status
from rths_stewart.backends.sim import SimBackend
from rths_stewart.driver import Driver
from rths_stewart.driver_compiled import CompiledDriver, driver_of
from rths_stewart.errors import KinematicsError, WorkspaceError
from rths_stewart.rig import StewartRig
from rths_stewart.rig_twin import RigTwin
from tests.support import scenario


def bits(values: tuple[object, ...]) -> bytes:
    flat: list[float] = []
    for value in values:
        flat.extend(value if isinstance(value, tuple) else (value,))  # type: ignore[arg-type]
    return struct.pack(f'{len(flat)}d', *flat)


def measurement(twin: RigTwin, j: int, attached: bool = True) -> Measurement:
    return Measurement(j, 0, Status.OK, 0, twin.legs(), twin.sensor_reading(attached), twin.specimen())


def command(j: int) -> tuple[float, float, float]:
    """The npc scenario's start moved by millimetres and milliradians, as a loop's command is."""
    return (0.017 + 0.002 * math.sin(0.03 * j), 0.069 + 0.001 * (1.0 - math.cos(0.02 * j)),
            0.2 + 0.01 * math.sin(0.01 * j))


@pytest.fixture(scope='module')
def params():
    return scenario('npc', 'run.rig=stewart')


def both(params) -> tuple[Driver, CompiledDriver, RigTwin]:
    num = params.num
    q_0 = through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r))
    objects, compiled = Driver(params, q_0), CompiledDriver(params, q_0)
    twin = RigTwin(params, objects.solution.lengths)
    tare = measurement(twin, 0, attached=False)
    objects.take_tare(tare)
    compiled.take_tare(tare)
    return objects, compiled, twin


def test_the_compiled_exchange_is_the_objects_exchange_to_the_bit(params):
    objects, compiled, twin = both(params)
    for j in range(300):  # FRESH_EVERY many times over: J lent, and evaluated anew
        m = measurement(twin, j)
        assert bits(compiled.interpret(m)) == bits(objects.interpret(m)), j
        assert compiled.iterations == objects.iterations, j
        q = command(j)
        setpoints = objects.setpoints(q)
        assert bits(compiled.setpoints(q)) == bits(setpoints), j
        twin.step(setpoints, params.run.exchange_every)
    assert compiled.solution == objects.solution  # the state brought back to the objects is theirs
    assert (compiled.before, compiled.objects.since_fresh) == (objects.before, objects.since_fresh)
    m = measurement(twin, 300)  # and the compiled driver goes on from there as the objects do
    assert bits(compiled.interpret(m)) == bits(objects.interpret(m))


def test_a_failing_fk_raises_the_objects_error_and_a_command_beyond_the_stroke_names_the_leg(params):
    objects, compiled, twin = both(params)
    legs = twin.legs()
    broken = Measurement(1, 0, Status.OK, 0, (legs[0] + 0.3, *legs[1:]), twin.sensor_reading(), twin.specimen())
    errors = []
    for driver in (objects, compiled):
        with pytest.raises(KinematicsError) as raised:
            driver.interpret(broken)
        errors.append(str(raised.value))
    assert errors[0] == errors[1]
    far = (0.017 + 0.5, 0.069, 0.2)
    errors = []
    for driver in (objects, compiled):
        with pytest.raises(WorkspaceError) as stroke:
            driver.setpoints(far)
        errors.append((str(stroke.value), stroke.value.leg))
    assert errors[0] == errors[1]


def test_a_driver_that_cannot_load_compiled_runs_the_objects_and_says_so(params, monkeypatch):
    monkeypatch.setattr(driver_compiled, 'compiled_driver_fault', lambda: 'NumbaError: no compiler here')
    num = params.num
    q_0 = through_pose_codec(interface_pose(num.x_0, num.y_0, num.phi_0, num.r))
    driver, why = driver_of(params, q_0)
    assert type(driver) is Driver
    assert why == 'NumbaError: no compiler here'
    safety_off = scenario('npc', 'run.rig=stewart', 'safety.enabled=false')
    rig = StewartRig(safety_off, {IP_COMMAND.name: q_0}, SimBackend(safety_off))
    assert type(rig.driver) is Driver
    assert 'NumbaError: no compiler here' in rig.report()['rig']['driver']  # type: ignore[index]
    monkeypatch.undo()
    compiled_rig = StewartRig(safety_off, {IP_COMMAND.name: q_0}, SimBackend(safety_off))
    assert type(compiled_rig.driver) is CompiledDriver
    assert 'driver' not in compiled_rig.report()['rig']  # type: ignore[operator]
