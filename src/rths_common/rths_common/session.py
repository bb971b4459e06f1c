"""A node's session: rclpy, its parameters, signals, its log, and its handshake with the launcher.

Every process of the loop is one `NodeSession`: it declares the bench's parameters
from the schema with their descriptors (unit, rule, read-only), validates them as the
engine does, turns SIGINT/SIGTERM into a clean stop, and, under the launcher, writes
``<node>.ready`` when connected and ``<node>.status.json`` when it ends.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from types import FrameType
from typing import Any, ClassVar

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import ok

from rths_common.errors import LockstepError, ParameterError
from rths_common.node_params import LIVE, declared_keys, upper_bound
from rths_common.params import SCHEMA, Parameters, Spec
from rths_common.ros import ServiceThread, parameter_overrides, prepare_environment, shut_down
from rths_common.stable_step import warnings as step_warnings
from rths_common.stops import StopNotices
from rths_common.usage import check_arguments, condensed
from rths_common.validation import from_flat

STATUS_DIR_ENV = 'RTHS_STATUS_DIR'
"""Where a node writes <node>.status.json when it ends (set by the launcher)."""
JOURNAL_DIR_ENV = 'RTHS_JOURNAL_DIR'
"""Where, under the launcher, each process journals what it records: the bag is written from there."""
RECORDER_GO_FILE = 'recorder.go'
"""In the status folder, the launcher's word that the loop is connected: the recorder subscribes then."""
PROFILE_DIR_ENV = 'RTHS_PROFILE_DIR'
"""If set, each node runs under cProfile and writes <node>.prof there (a development aid)."""
ROS_OWN_PARAMETERS = frozenset({'use_sim_time', 'start_type_description_service'})
"""Parameters every rclpy node declares itself; not part of the bench's schema."""
EXIT_FINISHED, EXIT_FAILED = 0, 1
EXIT_WRITE_ERROR = 74
"""EX_IOERR: the process could not write in the run folder; the launcher names it even where no report could go."""
EXIT_OF_SIGNAL = {'SIGINT': 130, 'SIGTERM': 143}
"""Exit status of a node stopped by a signal, as a shell reports it (128 + the signal's number)."""
PROGRESS_PERIOD_S = 1.0


def ros_parameters(node: Node) -> Parameters:
    """The parameters of a node that declares them from its overrides, validated exactly as the engine does."""
    values: dict[str, Any] = {}
    for name in node.list_parameters([], 0).names:  # depth 0: every parameter
        if name not in ROS_OWN_PARAMETERS:
            values[name] = _plain(node.get_parameter(name).value)
    return from_flat(values)


def _plain(value: object) -> object:
    return list(value) if isinstance(value, Sequence) and not isinstance(value, str) else value


def descriptor(spec: Spec) -> ParameterDescriptor:
    """What a parameter-describe call shows of a schema entry: its doc with unit and rule, read-only, its range.

    A ROS range is inclusive: "positive" (> 0) starts at the smallest positive double and says so
    in the constraints, as does an upper bound a pair rule excludes (safety.warn_ratio < 1). The
    parameters of `LIVE` are writable.
    """
    unit = f' [{spec.unit}]' if spec.unit else ''
    rule = '' if spec.rule == 'finite' else f' ({spec.rule.replace("_", "-")})'
    choices = f'; one of {", ".join(spec.choices)}' if spec.choices else ''
    per_dof = '; per DoF [x, y, phi], or one value for all three' if spec.per_dof else ''
    live = '; may be set while the node runs (validated as at start)' if spec.key in LIVE else ''
    d = ParameterDescriptor(name=spec.key, description=f'{spec.doc}{unit}{rule}{choices}{per_dof}{live}',
                            read_only=spec.key not in LIVE, dynamic_typing=True)
    if spec.rule == 'finite' or spec.kind not in (int, float):
        return d
    upper = upper_bound(spec.key)
    constraints = ['> 0 (0 excluded)' if spec.rule == 'positive' else '>= 0', *([upper[1]] if upper else [])]
    d.additional_constraints = '; '.join(constraints) + (', every entry' if spec.per_dof else '')
    if spec.per_dof:  # a ROS range bounds a scalar: the rule is in the constraints only
        return d
    if spec.kind is int:
        low = 1 if spec.rule == 'positive' else 0
        d.integer_range = [IntegerRange(from_value=low, to_value=int(upper[0]) if upper else 2**63 - 1, step=1)]
    else:
        low_f = math.ulp(0.0) if spec.rule == 'positive' else 0.0  # the smallest double above 0
        d.floating_point_range = [FloatingPointRange(from_value=low_f, to_value=upper[0] if upper else
                                                     sys.float_info.max, step=0.0)]
    return d


def declare_schema(node: Node, keys: Collection[str] | None = None) -> Parameters:
    """Validate the node's overrides against the schema, then declare ``keys`` (default: all) with descriptors."""
    overrides = {k: _plain(v) for k, v in parameter_overrides(node).items() if k not in ROS_OWN_PARAMETERS}
    params = from_flat(overrides)
    for key, value in params.flat().items():
        if keys is None or key in keys:
            node.declare_parameter(key, value, descriptor(SCHEMA[key]))
    return params


def live_change(params: Parameters, changes: Mapping[str, object]) -> Parameters:
    """``params`` with live ``changes`` (dotted keys of `LIVE`), validated as at start (a `ParameterError`)."""
    refused = sorted(set(changes) - LIVE)
    if refused:
        raise ParameterError([f'{key}: read-only while the node runs (live: {", ".join(sorted(LIVE))})'
                              for key in refused])
    return from_flat({**params.flat(), **{k: _plain(v) for k, v in changes.items()}})


def write_status(name: str, status: str, message: str, **details: object) -> None:
    """<node>.status.json for the launcher, when it asked for one (RTHS_STATUS_DIR)."""
    folder = os.environ.get(STATUS_DIR_ENV)
    if folder:
        record = {'node': name, 'status': status, 'message': message, **details}
        target = Path(folder) / f'{name}.status.json'
        partial = target.with_suffix('.tmp')
        try:
            partial.write_text(json.dumps(record) + '\n', encoding='utf-8')
            partial.replace(target)  # the launcher never reads half a report
        except OSError as err:  # a full disk or the folder removed: the exit status still tells the launcher
            with contextlib.suppress(OSError):
                print(f'{name}: its report could not be written ({err}): {message}', file=sys.stderr, flush=True)


class NodeSession:
    """rclpy and one node for the life of a process, with the bench's parameters and a clean stop."""

    NODE_CLASS: ClassVar[type[Node]] = Node
    """The rclpy node class (stewart_driver's is a managed node, rclpy.lifecycle)."""

    def __init__(self, name: str, args: list[str] | None = None, description: str = '',
                 block: str | None = None) -> None:
        check_arguments(name, description or f'{name}: a node of the bench.', (args or sys.argv)[1:])
        prepare_environment()
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        self.name = name
        self.node = self.NODE_CLASS(name, namespace='/rths')
        self.log = self.node.get_logger()
        self.stop_signal: str | None = None
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self._on_signal)
        try:
            self.params = declare_schema(self.node, declared_keys(block) if block else None)  # what it reads
        except ParameterError as err:
            self.close()
            raise LockstepError('refused', condensed(name, err)) from err
        for warning in step_warnings(self.params.flat()):  # what the step may not resolve (docs/MODEL.md §9)
            self.log.warning(warning)
        self.stops = StopNotices(self.node, name, self.params.ros.run_id)
        """This node's stop told to its peers, theirs heard while it waits (`rths_common.stops`)."""
        self.under_launcher = bool(os.environ.get(STATUS_DIR_ENV))
        self.node.add_on_set_parameters_callback(self._on_set)
        self._services: ServiceThread | None = None
        """The thread answering the node's services once it is whole (`answer_services`)."""
        self.report: dict[str, object] = {}
        """What the node wants in its status besides how it ended (e.g. the initial state)."""
        self.loop_started: float | None = None
        """When the first sample could go out (time.monotonic), for the node's loop time in its status."""
        self._next_progress = 0.0

    def answer_services(self) -> None:
        """Answer the node's services (parameters, an operator's) from a thread of their own, from now on.

        Called once the node is built: rclpy offers the parameter services from the node's creation, and a
        request answered during a subclass' construction met a half-built node (a set_parameters before its
        block's model existed raised in the callback, which ended the thread and every service with it).
        """
        if self._services is None:
            self._services = ServiceThread(self.node)

    def _on_signal(self, signum: int, _frame: FrameType | None) -> None:
        self.stop_signal = signal.Signals(signum).name

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        """`ros2 param set` on a `LIVE` parameter while the node runs: validated as at start, then applied."""
        changes = {p.name: p.value for p in parameters if p.name in SCHEMA}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.params = live_change(self.params, changes)
        except ParameterError as err:
            return SetParametersResult(successful=False, reason='; '.join(err.problems))
        self.apply_live(set(changes))
        self.log.info(f'set while running: {", ".join(f"{k} = {v}" for k, v in changes.items())}')
        return SetParametersResult(successful=True)

    def apply_live(self, keys: set[str]) -> None:
        """Take the live parameters ``keys`` from `params` (already replaced): a node's own hook."""

    def check_signal(self) -> None:
        """Stop at a wait if SIGINT or SIGTERM came, or a peer said it stopped (`StopNotices.heard`)."""
        if self.stop_signal is not None:
            raise LockstepError('interrupted', f'{self.name}: stopped by {self.stop_signal}', signal=self.stop_signal)
        self.stops.heard()

    def mark_ready(self) -> None:
        """Tell the launcher (if there is one) that this node is connected to its peers."""
        folder = os.environ.get(STATUS_DIR_ENV)
        if folder:
            (Path(folder) / f'{self.name}.ready').touch()
        self.log.info('connected to its peers')

    def progress(self, t: float) -> None:
        """About once a second: simulated time and real-time factor, at INFO (quiet under the launcher by default)."""
        now = time.monotonic()
        if now < self._next_progress or self.loop_started is None:
            return
        self._next_progress = now + PROGRESS_PERIOD_S
        wall = now - self.loop_started
        if wall > 0:
            self.log.info(f't = {t:.3f} s, real-time factor {t / wall:.2f}')

    def write_status(self, status: str, message: str, **details: object) -> None:
        """<node>.status.json for the launcher (`write_status`)."""
        write_status(self.name, status, message, **details)

    def close(self, exit_code: int = EXIT_FAILED) -> None:
        """Destroy the node and shut rclpy down (`shut_down`); safe to call twice."""
        if ok():
            services = getattr(self, '_services', None)  # close() may come from a failed constructor
            if services is not None:
                services.stop()
            shut_down(self.node, exit_code)
