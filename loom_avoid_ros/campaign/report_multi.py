"""The report's section on several obstacles at once (the ``crowd`` and ``pair`` families)."""

from __future__ import annotations

import collections
from typing import Any

from . import CONTROLLER_TITLES, MULTI_FAMILIES
from .markdown import fmt, harm_ci, pct, rate_ci, table
from .multi_families import CROWD_SIZE, PAIR_ANGLES, PAIR_SPREAD, sample_obstacles
from .results import CampaignResult

__all__ = ['multi_obstacle_section']

_ORDER = ('none', 'paper', 'node', 'hysteresis', 'reference')


def _counts(result: CampaignResult, family: str) -> collections.Counter[int]:
    """How many encounters of a family have 2, 3, ... obstacles."""
    run = result.run(family)
    return collections.Counter(len(sample_obstacles(family, s, result.settings,
                                                    result.law.params)) for s in run.seeds)


def multi_obstacle_section(result: CampaignResult, doc: dict[str, Any]) -> list[str]:
    """Markdown lines of the "Several obstacles at once" section (empty without its families).

    Args:
        result: The campaign.
        doc: ``result.to_dict(encounters=False)`` (its per-family aggregates).
    """
    families = [f for f in doc['by_family'] if f in MULTI_FAMILIES]
    if not families:
        return []
    lo, hi = CROWD_SIZE
    a_lo, a_hi = PAIR_ANGLES
    out = ['## Several obstacles at once\n',
           f'`crowd`: {lo} to {hi} constant-velocity obstacles per encounter, each from a '
           'random direction at a random speed up to V_o,max, aimed within the miss range at'
           ' its own conflict time; `pair`: two simultaneous threats, one from the left '
           f'({a_lo:g} to {a_hi:g} deg) and one from the right, conflict times at most '
           f'{PAIR_SPREAD:g} s apart. The controller acts on one obstacle at a time, chosen '
           "by the multi-obstacle selection rule (the scenarios' `selection:` default), and "
           'with the escape side rule the heading it turns to also respects every other '
           'obstacle whose engage condition holds (`selection.combine_escape`, '
           '`core/multi_escape.py`); the full-information reference searches its escape '
           'manoeuvres against every obstacle (a dodge runs from the nearest). T entry, '
           'collision and harm are over all obstacles: an encounter enters T if the robot '
           'enters it with respect to any obstacle, and harm means no avoidance stays '
           'outside T with respect to every obstacle while the controller enters it. The '
           "paper's theorem covers one obstacle, so it applies to none of these "
           'encounters.\n']
    for family in families:
        counts = _counts(result, family)
        out.append(f'*{family}: ' + ', '.join(f'{counts[k]} encounters with {k} obstacles'
                                             for k in sorted(counts)) + '.*\n')
    rows = []
    for family in families:
        aggs = doc['by_family'][family]
        for name in _ORDER:
            agg = aggs.get(name)
            if agg is None:
                continue
            dev = agg.get('deviation', {})
            safe, unsafe = dev.get('none_safe', {}), dev.get('none_unsafe', {})
            rows.append([family, CONTROLLER_TITLES[name], str(agg['n']),
                         pct(agg['collision_rate']), rate_ci(agg),
                         '-' if name == 'none' else harm_ci(agg),
                         str(agg.get('none_safe_n', 'n/a')),
                         fmt(safe.get('p50'), '.2f'), fmt(unsafe.get('p50'), '.2f'),
                         fmt(agg['rho_min']['p5']), fmt(agg['rho_min']['p50'], '.2f')])
    out.append(table(['family', 'controller', 'n', 'collision', 'enters T [95 % CI]',
                      'harm [95 % CI] (count)', 'no avoidance outside T',
                      'deviation p50 (no avoidance safe) [m]', 'deviation p50 (not safe) [m]',
                      'rho_min p5 [m]', 'p50'], rows) + '\n')
    out.append('*Deviation: the largest distance to the virtual target [m]. rho_min: the '
               'smallest range to any obstacle.*\n')
    return out
