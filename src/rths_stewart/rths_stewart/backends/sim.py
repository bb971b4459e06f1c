"""The `sim` backend: the virtual rig in process, stepped one exchange per write (docs/MODEL.md §13)."""

from __future__ import annotations

from collections.abc import Sequence

from rths_common.errors import LifecycleError
from rths_common.params import Parameters
from rths_stewart.backends.base import NAN6, Measurement, RigBackend, Status
from rths_stewart.errors import RigFaultError
from rths_stewart.platform import kinematics_of
from rths_stewart.rig_twin import RampLegs, RigTwin, load_compiled


class SimBackend(RigBackend):
    """The platform's and the specimen's twins (`RigTwin`): each write advances them N samples of ΔT.

    A move outside the loop advances the legs alone (`RampLegs`) for its span, from home before the first
    configure; configure then re-creates the twin at rest at its lengths once the legs are there.
    """

    def __init__(self, params: Parameters) -> None:
        self._params = params
        self._mover: RampLegs | None = None
        self._home = kinematics_of(params.stewart).geometry.home_lengths
        self._samples = params.run.exchange_every
        self._exchange_ns = params.run.exchange_ns
        self._twin: RigTwin | None = None
        self._last: Measurement | None = None
        load_compiled()  # the twin's samples, before the loop's first exchange waits on them

    @property
    def twin(self) -> RigTwin:
        """The rig's twin, once configured."""
        if self._twin is None:
            raise LifecycleError('the sim backend is not configured')
        return self._twin

    def _measurement(self, sequence: int, t_ns: int, status: Status, attached: bool = True) -> Measurement:
        twin = self.twin
        return Measurement(sequence, t_ns, status, 0, twin.legs(), twin.sensor_reading(attached), twin.specimen())

    def _configure(self, lengths: Sequence[float]) -> Measurement:
        if self._mover is not None:
            why = self._mover.not_at_rest_at(lengths)
            if why is not None:
                raise RigFaultError(f'the sim rig cannot configure at {tuple(lengths)}: {why}')
            self._mover = None
        self._twin = RigTwin(self._params, lengths)
        return self._measurement(0, 0, Status.INACTIVE, attached=False)

    def _activate(self) -> Measurement:
        return self._measurement(0, 0, Status.OK)

    def _write(self, sequence: int, t_ns: int, setpoints: Sequence[float]) -> None:
        self.twin.step(setpoints, self._samples)
        self._last = self._measurement(sequence, t_ns + self._exchange_ns, Status.OK)

    def _read(self) -> Measurement:
        if self._last is None:
            raise LifecycleError('the sim backend was read before its first write')
        return self._last

    def _move(self, sequence: int, t_ns: int, setpoints: Sequence[float], span_ns: int) -> Measurement:
        if self._mover is None:
            self._mover = RampLegs.of_rig(self._params, self._twin, self._home)
        self._mover.step(setpoints, span_ns // self._params.run.dt_ns)
        return Measurement(sequence, t_ns + span_ns, Status.OK, 0, self._mover.legs(), NAN6)

    def _hold(self) -> None:
        """The twin's legs keep their setpoints; nothing moves them further."""

    def _deactivate(self) -> None:
        self._last = None
