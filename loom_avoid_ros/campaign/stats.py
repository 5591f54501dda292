"""Rates with 95 % Wilson intervals and quantiles of a controller's per-encounter metrics."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..core.batch import BatchSummary

__all__ = ['num', 'wilson', 'quantiles', 'aggregate', 'harm', 'significant']


def num(value: Any, digits: int = 6) -> Any:
    """JSON-safe number: non-finite -> None, floats to ``digits`` significant digits."""
    if isinstance(value, (bool, int)) or value is None:
        return value
    value = float(value)
    if not math.isfinite(value):
        return None
    return float(f'{value:.{digits}g}')


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson interval of a rate k/n (nan, nan for n = 0)."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def quantiles(values: np.ndarray) -> dict[str, Any]:
    """Median, 99th percentile and maximum (None each when there are no values)."""
    if len(values) == 0:
        return {'p50': None, 'p99': None, 'max': None}
    return {'p50': num(np.median(values)), 'p99': num(np.percentile(values, 99)),
            'max': num(np.max(values))}


def _rate(hit: np.ndarray, sub: np.ndarray) -> float:
    return float(np.count_nonzero(hit & sub)) / max(int(np.count_nonzero(sub)), 1)


def aggregate(summary: BatchSummary, mask: np.ndarray | None = None,
              reference: BatchSummary | None = None,
              baseline: BatchSummary | None = None) -> dict[str, Any]:
    """Rates and quantiles of one controller over (a subset of) encounters.

    Args:
        summary: The controller's per-encounter metrics.
        mask: Encounters to include (default all).
        reference: The reference's metrics, to also report the rate over avoidable encounters.
        baseline: No avoidance's metrics on the same encounters, to also report harm
            (:func:`harm`) and the deviation split by whether no avoidance was safe.
    """
    mask = np.ones(summary.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    n = int(np.count_nonzero(mask))
    if n == 0:
        return {'n': 0}
    entered = summary.entered_anti_target
    rho = summary.rho_min[mask]
    applies = mask & summary.theorem_applies
    rejoin = summary.rejoin_time[mask]
    rejoined = np.isfinite(rejoin)
    u_ca = summary.max_abs_u_ca[mask]
    out: dict[str, Any] = {
        'n': n,
        'collision_rate': _rate(summary.collided, mask),
        'anti_target_rate': _rate(entered, mask),
        'anti_target_ci95': [num(x) for x in wilson(int(np.count_nonzero(entered & mask)), n)],
        'rho_min': {f'p{q}': num(np.percentile(rho, q)) for q in (1, 5, 50)},
        'tau_min_p50': num(np.median(summary.tau_min[mask])),
        'max_abs_u_ca': {'p50': num(np.median(u_ca)), 'p99': num(np.percentile(u_ca, 99)),
                         'max': num(np.max(u_ca))},
        'max_abs_u_ca_outside_T': quantiles(summary.max_abs_u_ca[mask & ~entered]),
        'saturated_time_fraction_mean': num(np.mean(summary.saturated_time_fraction[mask])),
        'saturated_fraction_engaged_mean': num(np.mean(summary.saturated_fraction[mask])),
        'max_tracking_error_p50': num(np.median(summary.max_tracking_error[mask])),
        'rejoined_fraction': num(np.mean(rejoined)),
        'rejoin_time_p50': num(np.median(rejoin[rejoined])) if rejoined.any() else None,
        'theorem_applies_n': int(np.count_nonzero(applies)),
    }
    if out['theorem_applies_n']:
        k = int(np.count_nonzero(entered & applies))
        out['theorem_applies_anti_target_rate'] = k / out['theorem_applies_n']
        out['theorem_applies_anti_target_ci95'] = [num(x) for x in
                                                   wilson(k, out['theorem_applies_n'])]
        out['theorem_applies_collision_rate'] = _rate(summary.collided, applies)
    if reference is not None:
        avoidable = mask & ~reference.entered_anti_target
        out['avoidable_n'] = int(np.count_nonzero(avoidable))
        if out['avoidable_n']:
            out['avoidable_anti_target_rate'] = _rate(entered, avoidable)
            both = avoidable & applies
            out['avoidable_theorem_applies_n'] = int(np.count_nonzero(both))
            if out['avoidable_theorem_applies_n']:
                out['avoidable_theorem_applies_anti_target_rate'] = _rate(entered, both)
    if baseline is not None:
        out.update(harm(summary, baseline, mask))
    return out


def harm(summary: BatchSummary, baseline: BatchSummary,
         mask: np.ndarray | None = None) -> dict[str, Any]:
    """What the avoidance itself caused, over (a subset of) encounters.

    Harm: the encounter is one where no avoidance (``baseline``) stays outside T and this
    controller enters T. Returns ``none_safe_n`` (encounters no avoidance keeps outside T),
    ``harm_n``, ``harm_rate`` = harm_n / n (share of all the encounters) with its 95 % Wilson
    interval ``harm_ci95``, and ``deviation``: the max tracking error [m] (n, p50, p99, max)
    where no avoidance was safe -- the price paid for nothing -- and where it was not.
    """
    mask = np.ones(summary.n, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    n = int(np.count_nonzero(mask))
    safe = mask & ~baseline.entered_anti_target
    unsafe = mask & baseline.entered_anti_target
    k = int(np.count_nonzero(safe & summary.entered_anti_target))
    error = summary.max_tracking_error
    return {
        'none_safe_n': int(np.count_nonzero(safe)), 'harm_n': k,
        'harm_rate': k / n if n else None,
        'harm_ci95': [num(x) for x in wilson(k, n)],
        'deviation': {
            'none_safe': {'n': int(np.count_nonzero(safe)), **quantiles(error[safe])},
            'none_unsafe': {'n': int(np.count_nonzero(unsafe)), **quantiles(error[unsafe])}},
    }


def significant(a: Mapping[str, Any], b: Mapping[str, Any], key: str = 'anti_target') -> int:
    """-1 / +1 when a's ``key`` rate is below / above b's with disjoint 95 % intervals."""
    ca, cb = a.get(f'{key}_ci95'), b.get(f'{key}_ci95')
    if not ca or not cb or None in ca or None in cb:
        return 0
    if ca[1] < cb[0]:
        return -1
    if ca[0] > cb[1]:
        return 1
    return 0
