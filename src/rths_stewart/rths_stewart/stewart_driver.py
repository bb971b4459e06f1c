"""stewart_driver: the Stewart platform's driver, in place of transfer_node and exp_node (docs/ARCHITECTURE.md).

It reads ip/command and gives ip/actual, wrench/measured, the specimen's diagnostics and the
rig's (rths_common.topics.RIG_TOPICS), the block 'rig' of the step contract; the hardware is
``stewart.backend``: 'sim' (the rig's twin in process) or udp://HOST:PORT (rig_emulator or a
real controller speaking the rig protocol, docs/STEWART.md).

A managed node (rclpy.lifecycle): configure ramps the rig to the start pose, activate turns the
drives on and lets the loop start, deactivate holds, cleanup and shutdown ramp home with the
drives off (`rths_stewart.managed`). `rths run` drives the transitions; by hand, an operator:

    ros2 run rths_stewart stewart_driver --ros-args --params-file config/paper.yaml
        --params-file config/scenarios/npc.yaml -p stewart.backend:=udp://127.0.0.1:7400  (one line)
    ros2 lifecycle set /rths/stewart_driver configure; ros2 lifecycle set /rths/stewart_driver activate
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from typing import Any, cast

from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from sensor_msgs.msg import JointState

from rths_common.errors import LockstepError, SafetyStopError
from rths_common.lockstep import LockstepNode, run_node
from rths_common.params import Parameters
from rths_common.status import STATUS_QOS, Report
from rths_common.step import Inputs
from rths_common.topics import JOINT_STATES
from rths_stewart.driver_compiled import compiled_driver_fault
from rths_stewart.errors import TransitionRefusedError
from rths_stewart.managed import ACTIVE, RigLifecycle
from rths_stewart.rig import StewartRig
from rths_stewart.rig_twin import load_compiled

WAIT_SLICE_S = 0.01
"""How often the driver looks whether it was activated, signals between."""
LEGS_PERIOD_S = 0.1
"""rig/joint_states ten times a second (status for viewers; the bag has every exchange's rig/legs_*)."""
LEG_NAMES = tuple(f'leg_{i}' for i in range(1, 7))
STARTING_S = 30.0
"""How long a transition asked for while the node starts (its services answer first) waits for it."""


class ManagedNode(LifecycleNode):
    """The driver's rclpy node: each lifecycle transition handed to its `RigLifecycle`, refusals logged.

    A transition the rig does not allow, or one that faults (the drives then off), fails: the
    node stays in its state and its log (and /rosout) says why.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:  # noqa: ANN401 - rclpy's Node keywords
        self.driver: ManagedDriver | None = None
        self.attached = threading.Event()
        """Set once the driver is built: a transition asked for while the node starts waits for it."""
        super().__init__(node_name, **kwargs)

    def _transition(self, name: str) -> TransitionCallbackReturn:
        log = self.get_logger()
        if not self.attached.wait(STARTING_S) or self.driver is None:
            log.warning(f'{self.get_name()}: {name} refused: the node did not finish starting within {STARTING_S} s')
            return TransitionCallbackReturn.FAILURE
        driver = self.driver
        lifecycle = driver.lifecycle
        try:
            done = getattr(lifecycle, name)()
        except TransitionRefusedError as err:
            log.warning(str(err))
            driver.refusal = str(err)
            return TransitionCallbackReturn.FAILURE
        except SafetyStopError as err:  # the supervisor stopped a ramp: the run stops (the legs are not home)
            log.error(str(err))
            driver.refusal, driver.stop_error = str(err), err
            return TransitionCallbackReturn.FAILURE
        except Exception as err:  # noqa: BLE001 - a fault of the rig: the transition fails and says why
            message = f'{self.get_name()}: {name} failed, drives off: {type(err).__name__}: {err}'
            log.error(message)
            driver.refusal = message
            return TransitionCallbackReturn.FAILURE
        log.info(f'{name}: {done}')
        if lifecycle.hold_requested is not None:
            driver.request_stop('hold', lifecycle.hold_requested)
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Ramp to the start pose, the backend configured and tared there."""
        return self._transition('configure')

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drives on: the loop may start."""
        return self._transition('activate')

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Hold at rest (a running loop stops with a hold)."""
        return self._transition('deactivate')

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Ramp home, drives off."""
        return self._transition('cleanup')

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Ramp home, drives off."""
        return self._transition('shutdown')


class ManagedDriver(LockstepNode):
    """The block 'rig' as a managed node: its loop starts once the rig is active, from the rig configured for it."""

    NODE_CLASS = ManagedNode

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__('stewart_driver', 'rig', self._rig_for, args)
        self.lifecycle = RigLifecycle(self.params)
        self.refusal: str | None = None
        """The last transition refused or failed, and why (named where the driver times out waiting)."""
        self.stop_error: SafetyStopError | None = None
        """The supervisor's stop of a ramp in a transition: the run's stop, raised by the loop's thread."""
        self._legs_sent = -1
        self._joint_states = self.node.create_publisher(JointState, JOINT_STATES, STATUS_QOS)
        self._legs_timer = self.node.create_timer(LEGS_PERIOD_S, self.publish_legs)
        node = cast('ManagedNode', self.node)
        node.driver = self
        node.attached.set()

    def status_source(self) -> object:
        """The rig once configured, before the loop takes it too: its backend's and supervisor's state."""
        return self.model if self.model is not None else self.lifecycle.rig

    def status_reports(self) -> list[Report]:
        """The lock-step node's diagnostics, with the lifecycle state."""
        reports = super().status_reports()
        reports[0].values['lifecycle state'] = self.lifecycle.state
        return reports

    def publish_legs(self) -> None:
        """The legs of the last exchange given as sensor_msgs/JointState, stamped t_j (only when there is a new one)."""
        rig = self.status_source()
        legs = rig.legs if isinstance(rig, StewartRig) else None
        if legs is None or legs[0] == self._legs_sent:
            return
        j, lengths, speeds, forces = legs
        self._legs_sent = j
        message = JointState(name=list(LEG_NAMES), position=list(lengths), velocity=list(speeds),
                             effort=list(forces))
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(j * self.exchange_ns, 1_000_000_000)
        message.header.frame_id = self.params.ros.frame_id
        self._joint_states.publish(message)

    def _rig_for(self, _params: Parameters, start: Inputs) -> StewartRig:
        try:
            return self.lifecycle.take(start)
        except TransitionRefusedError as err:
            raise LockstepError('refused', str(err)) from err

    def before_loop(self) -> None:
        """Wait until the rig is active (the launcher or an operator drives the transitions), ros.startup_timeout."""
        if self.lifecycle.state == ACTIVE:
            return
        fqn = self.node.get_fully_qualified_name()
        self.phase = 'waiting to be configured and activated'
        self.log.info(f'waiting to be configured and activated (ros2 lifecycle set {fqn} configure, then activate)')
        deadline = time.monotonic() + self.params.ros.startup_timeout
        while self.lifecycle.state != ACTIVE:
            self.check_signal()
            if self.stop_error is not None:
                raise self.stop_error  # held or aborted as the supervisor says, before the first sample
            if time.monotonic() > deadline:
                why = f'; the last transition: {self.refusal}' if self.refusal else ''
                state = self.lifecycle.state
                raise LockstepError('timeout', f'{self.name}: not activated within {self.params.ros.startup_timeout} s '
                                    f'(lifecycle state {state}{why}): ros2 lifecycle set {fqn} configure, then '
                                    'activate', waiting_for='lifecycle', lifecycle_state=state)
            time.sleep(WAIT_SLICE_S)
        self.loop_started = time.monotonic()

    def close(self, exit_code: int = 1) -> None:
        """The loop is over (its end or stop ramped the rig home); a rig configured for it but never run goes home."""
        lifecycle = getattr(self, 'lifecycle', None)  # none where the parameters were refused
        if lifecycle is not None:
            never_ran = lifecycle.ended() == 'waiting'  # after a transition under way, e.g. a configure's ramp
            rig = lifecycle.rig
            if rig is not None and never_ran:
                try:
                    rig.end()  # e.g. SIGINT before the loop: the ramp home, drives off
                    self.log.info(f'{self.name}: ramped home, drives off (the run ended before its loop)')
                except Exception as err:  # noqa: BLE001 - the stop is what is reported; the drives go off
                    self.log.error(f'{self.name}: the ramp home failed: {type(err).__name__}: {err}')
                    rig.close()
        super().close(exit_code)


def preload() -> None:
    """The compiled exchange and the sim backend's virtual rig loaded (numba imported), a fault left for configure.

    In a thread from the process's start: the node comes up and the lifecycle manager starts meanwhile,
    so the configure finds them loaded instead of loading them (some tenths of a second) itself.
    """
    if compiled_driver_fault() is None:
        with contextlib.suppress(Exception):  # the sim backend loads it again at configure, and says why it cannot
            load_compiled()


def main(args: list[str] | None = None) -> None:
    """Entry point of ``stewart_driver``: the `StewartRig` block of the step contract over ROS 2, managed."""
    threading.Thread(target=preload, name='preload', daemon=True).start()
    sys.exit(run_node('stewart_driver', ManagedDriver, args))


__all__ = ['ManagedDriver', 'ManagedNode', 'main']

if __name__ == '__main__':
    main()
