"""ROS 2 parameter files (``/**: ros__parameters:``), ``key=value`` overrides, and the resolved set written back."""

from __future__ import annotations

import threading
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rths_common.errors import ParameterError
from rths_common.params import Parameters
from rths_common.validation import from_flat

if TYPE_CHECKING:
    from ruamel.yaml import YAML


def _flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in tree.items():
        dotted = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(_flatten(value, dotted + '.'))
        else:
            out[dotted] = list(value) if isinstance(value, list) else value
    return out


_PARSERS = threading.local()


def _yaml() -> YAML:
    """The calling thread's parser: making one looks for ruamel's plug-ins on disk; a loader is not shared.

    ruamel.yaml is loaded here, on the first use: a node process, which takes its parameters from rcl, never does.
    """
    yaml: YAML | None = getattr(_PARSERS, 'yaml', None)
    if yaml is None:
        from ruamel.yaml import YAML  # noqa: PLC0415 - a fifth of a node's start-up, and the nodes need none
        yaml = YAML(typ='safe', pure=True)  # YAML 1.2: 1e4 is a float, as for rcl's parser
        yaml.default_flow_style = None
        _PARSERS.yaml = yaml
    return yaml


def load_parameter_file(path: Path | str) -> dict[str, Any]:
    """The dotted parameters of a ROS 2 parameter file's ``/**`` section."""
    path = Path(path)
    try:
        tree = _yaml().load(path.read_text(encoding='utf-8'))
    except OSError as err:
        raise ParameterError([f'{path}: cannot read ({err.strerror})']) from err
    except Exception as err:
        raise ParameterError([f'{path}: not valid YAML ({err})']) from err
    if tree is None:
        return {}
    if not isinstance(tree, Mapping) or set(tree) != {'/**'} or not isinstance(tree['/**'], Mapping) \
            or set(tree['/**']) != {'ros__parameters'}:
        raise ParameterError([f'{path}: expected a ROS 2 parameter file of the form "/**: ros__parameters: ..."'])
    params = tree['/**']['ros__parameters'] or {}
    if not isinstance(params, Mapping):
        raise ParameterError([f'{path}: ros__parameters must be a mapping'])
    return _flatten(params)


def parse_value(text: str) -> object:
    """A command-line value, read as YAML 1.2 (``400``, ``1e-3``, ``true``, ``[1, 2, 3]``, ``lag``)."""
    if text.strip().lower().lstrip('+-') in ('nan', 'inf', 'infinity'):
        return float(text)  # so that validation can say "must be finite"
    try:
        return _yaml().load(text)
    except Exception:  # noqa: BLE001 - keep the text; validation says what is wrong
        return text


def merge_overrides(values: Mapping[str, object], overrides: Iterable[tuple[str, object]]) -> dict[str, object]:
    """``values`` with overrides applied; string values are parsed as YAML."""
    merged = dict(values)
    for key, value in overrides:
        merged[key] = parse_value(value) if isinstance(value, str) else value
    return merged


def parse_assignment(text: str) -> tuple[str, str]:
    """``key=value`` (also the ROS form ``key:=value``) into its parts."""
    for sep in (':=', '='):
        if sep in text:
            key, value = text.split(sep, 1)
            return key.strip(), value.strip()
    raise ParameterError([f'{text!r}: an override must read key=value, e.g. npc.g_p=400'])


def load(files: Iterable[Path | str], overrides: Iterable[str] = ()) -> Parameters:
    """Parameter files, later ones overlaying earlier ones, then ``key=value`` overrides."""
    values: dict[str, object] = {}
    for path in files:
        values.update(load_parameter_file(path))
    return from_flat(merge_overrides(values, (parse_assignment(o) for o in overrides)))


def with_overrides(params: Parameters, **changes: str) -> Parameters:
    """A copy of ``params`` with ``key=value`` overrides applied, validated again."""
    return from_flat(merge_overrides(params.flat(), changes.items()))


def _yaml_scalar(value: object) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return repr(value)  # shortest round-trip form of a float


def to_yaml(params: Parameters) -> str:
    """The resolved parameters as a ROS 2 parameter file, readable by `load` and by rcl; floats round-trip."""
    lines = ['/**:', '  ros__parameters:']
    open_path: list[str] = []  # the mappings the last key opened (section, and e.g. compensation's model)
    for key, value in params.flat().items():
        *path, name = key.split('.')
        shared = 0
        while shared < min(len(path), len(open_path)) and path[shared] == open_path[shared]:
            shared += 1
        lines += [f'{"  " * (depth + 2)}{part}:' for depth, part in enumerate(path) if depth >= shared]
        open_path = path
        text = '[' + ', '.join(_yaml_scalar(v) for v in value) + ']' if isinstance(value, list) else _yaml_scalar(value)
        lines.append(f'{"  " * (len(path) + 2)}{name}: {text}')
    return '\n'.join(lines) + '\n'
