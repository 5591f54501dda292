"""Locating shipped configuration and reading parameter files (plain or ROS params-file YAML)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from .controller import ControllerConfig, check_limits
from .errors import ParameterError
from .params import AvoidanceParams
from .tracking import TrackingGains

__all__ = ['share_dir', 'read_parameters', 'split_parameters', 'load_law']

_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # libyaml: the same data, ~10x faster

_PACKAGE = 'loom_avoid_ros'


def share_dir() -> Path:
    """The package's ``config`` folder: the source tree's, else the installed share/ copy."""
    source = Path(__file__).resolve().parents[2] / 'config'
    if source.is_dir():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(_PACKAGE)) / 'config'
    except Exception as exc:  # noqa: BLE001 - any lookup failure means "not installed"
        raise ParameterError('', f'cannot find the {_PACKAGE} config folder '
                                 f'(not in a source tree, not in an ament index): {exc}') from None


def _flatten(data: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def read_parameters(path: str | Path, node: str = 'avoidance') -> dict[str, Any]:
    """Parameters of ``node`` from a ROS params file, or a plain mapping file.

    A ROS params file maps node names to ``ros__parameters``. Sections that apply to ``node``
    are merged from the least to the most specific: ``/**``, then ``/**/node``, then
    ``node``, ``/node`` or any ``/<namespace>/node``. Nested keys are joined with dots, as ROS
    does.

    Raises:
        ParameterError: The file is unreadable, not YAML, or not a mapping.
    """
    path = Path(path)
    try:
        data = yaml.load(path.read_text(encoding='utf-8'), Loader=_LOADER)  # noqa: S506
    except OSError as exc:
        raise ParameterError('', f'{path}: cannot read: {exc.strerror or exc}') from None
    except yaml.YAMLError as exc:
        raise ParameterError('', f'{path}: not valid YAML: {exc}') from None
    if not isinstance(data, Mapping):
        raise ParameterError('', f'{path}: expected a mapping at the top level')
    sections = [v for v in data.values() if isinstance(v, Mapping) and 'ros__parameters' in v]
    if not sections:
        return _flatten(data)
    merged: dict[str, Any] = {}
    specific = [k for k in data if isinstance(k, str) and k not in ('/**', f'/**/{node}')
                and (k == node or k.endswith(f'/{node}'))]
    for key in ('/**', f'/**/{node}', *specific):
        section = data.get(key)
        if isinstance(section, Mapping):
            params = section.get('ros__parameters') or {}
            if not isinstance(params, Mapping):
                raise ParameterError('', f'{path}: {key}.ros__parameters must be a mapping')
            merged.update(_flatten(params))
    return merged


def split_parameters(values: Mapping[str, Any], source: str = '<parameters>'
                     ) -> tuple[AvoidanceParams, ControllerConfig, TrackingGains, dict[str, Any]]:
    """Split a flat parameter mapping into the law, controller and tracking parts.

    Returns:
        (law parameters, controller tuning, tracking gains, the remaining keys).

    Raises:
        ParameterError: A value is invalid (names the field and ``source``).
    """
    rest = dict(values)
    built = []
    for cls in (AvoidanceParams, ControllerConfig, TrackingGains):
        names = {f.name for f in dataclasses.fields(cls)}
        part = {k: rest.pop(k) for k in list(rest) if k in names}
        try:
            built.append(cls(**part))
        except ParameterError as exc:
            raise ParameterError(exc.field, f'{exc.reason} (in {source})') from None
        except TypeError as exc:
            raise ParameterError('', f'{source}: {exc}') from None
    try:
        check_limits(built[0], built[1])
    except ParameterError as exc:
        raise ParameterError(exc.field, f'{exc.reason} (in {source})') from None
    return built[0], built[1], built[2], rest


def load_law(path: str | Path, node: str = 'avoidance'
             ) -> tuple[AvoidanceParams, ControllerConfig, TrackingGains, dict[str, Any]]:
    """:func:`read_parameters` then :func:`split_parameters`."""
    return split_parameters(read_parameters(path, node), str(path))
