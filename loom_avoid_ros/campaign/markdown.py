"""Formatting helpers of the report's Markdown: percentages, numbers, tables, links."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ['pct', 'fmt', 'table', 'rel', 'rate_ci', 'harm_ci']


def pct(x: float | None, digits: int = 1) -> str:
    """A rate as '12.3 %' ('n/a' for None)."""
    return 'n/a' if x is None else f'{100.0 * x:.{digits}f} %'


def fmt(x: float | None, spec: str = '.3f') -> str:
    """A number formatted with ``spec`` ('n/a' for None)."""
    return 'n/a' if x is None else format(x, spec)


def table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table, numbers right-aligned (all columns but the first)."""
    lines = ['| ' + ' | '.join(headers) + ' |',
             '|' + '|'.join('---' if i == 0 else '---:' for i in range(len(headers))) + '|']
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return '\n'.join(lines)


def rel(path: Path, start: Path) -> str:
    """Link to ``path`` from the Markdown file ``start``."""
    return os.path.relpath(path, start.parent).replace(os.sep, '/')


def rate_ci(agg: Mapping[str, Any], key: str = 'anti_target') -> str:
    """'12.3 % [11.0, 13.6]' from an aggregate's rate and its Wilson interval."""
    prefix = '' if key == 'anti_target' else key + '_'
    rate = agg.get(f'{prefix}anti_target_rate')
    ci = agg.get(f'{prefix}anti_target_ci95')
    if rate is None:
        return 'n/a'
    if not ci or ci[0] is None:
        return pct(rate)
    return f'{pct(rate)} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]'


def harm_ci(agg: Mapping[str, Any]) -> str:
    """'1.2 % [0.8, 1.7] (24)' from an aggregate's harm rate, Wilson interval and count."""
    rate = agg.get('harm_rate')
    if rate is None:
        return 'n/a'
    ci = agg.get('harm_ci95') or [None, None]
    interval = f' [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]' if ci[0] is not None else ''
    return f'{pct(rate)}{interval} ({agg["harm_n"]})'
