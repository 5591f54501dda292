"""Counterexamples as replayable scenario files and CSV; the JSON document on disk."""

from __future__ import annotations

import csv
import json
import math
import textwrap
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from . import CONTROLLER_TITLES
from .results import CLASS_TEXT, CampaignResult
from .sampling import encounter_mapping_for
from .settings import controller_configs

__all__ = ['counterexample_name', 'export_counterexamples', 'representative',
           'write_counterexample_csv', 'write_json']


def counterexample_name(cx: Mapping[str, Any]) -> str:
    """File stem of a counterexample: controller, family and encounter seed."""
    return f'cx_{cx["controller"]}_{cx["family"].replace("-", "")}_s{cx["seed"]}'


def export_counterexamples(result: CampaignResult, folder: Path,
                           chosen: Sequence[Mapping[str, Any]] | None = None) -> list[Path]:
    """Write counterexamples as scenario YAMLs that ``simulate`` and ``demo`` replay.

    Each file holds the encounter, the gains and the controller tuning that failed, so the
    pure-core sim and the ROS loop run exactly that controller.

    Args:
        result: The campaign (its settings and gains).
        folder: Output folder.
        chosen: Counterexamples to write (default: all of ``result.counterexamples``).

    Returns:
        The files written, in the order of the counterexamples.
    """
    configs = controller_configs(result.law.controller)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for cx in (result.counterexamples if chosen is None else chosen):
        mapping = encounter_mapping_for(cx['family'], cx['seed'], result.settings, result.law,
                                        configs[cx['controller']])
        mapping['name'] = counterexample_name(cx)
        mapping['description'] = (
            f'Counterexample ({CONTROLLER_TITLES[cx["controller"]]}): {cx["family"]} '
            f'obstacle at {cx["speed"]:.2f} m/s from {cx["angle_deg"] + 0.0:.0f} deg, aimed '
            f'{cx["miss"]:+.2f} m off, conflict at {cx["t_conflict"]:.1f} s. The theorem\'s '
            f'assumptions hold (starts outside A, obstacle within V_o,max / psi_dot_o,max / '
            f'a_o,max, robot speed in [V_r,min, V_r,max]), yet the robot enters T at '
            f't = {cx["t_enter"]:.2f} s (rho_min {cx["rho_min"]:.3f} m). Class: '
            f'{CLASS_TEXT[cx["class"]]}. Found by campaign seed {result.settings.seed} '
            f'(encounter seed {cx["seed"]}).')
        path = folder / f'{mapping["name"]}.yaml'
        path.write_text(yaml.safe_dump(mapping, sort_keys=False, width=99), encoding='utf-8')
        paths.append(path)
    return paths


_QUOTAS = ((('law', 'node'), 2), (('law', 'paper'), 2), (('actuator limits', 'node'), 1),
           (('actuator limits', 'paper'), 1), (('unavoidable', 'node'), 1),
           (('avoidable', 'node'), 2), (('avoidable', 'paper'), 2))


def representative(cxs: Sequence[Mapping[str, Any]], v_r_max: float = math.inf
                   ) -> list[dict[str, Any]]:
    """A handful of counterexamples: per (class, controller) a quota, the worst first.

    At most one per family within a group and one per encounter overall. A pursuer faster
    than ``v_r_max`` [m/s] is avoidable only because the run ends (the robot flees), so it
    represents only the unavoidable class.
    """
    picked: list[dict[str, Any]] = []
    seeds: set[int] = set()
    for (klass, ctl), quota in _QUOTAS:
        group = sorted((c for c in cxs if c['class'] == klass and c['controller'] == ctl
                        and (klass == 'unavoidable' or c['family'] != 'pursuit'
                             or c['speed'] <= v_r_max)),
                       key=lambda c: (c['rho_min'] if c['rho_min'] is not None else 0.0))
        families: set[str] = set()
        for cx in group:
            if len(families) >= quota:
                break
            if cx['family'] in families or cx['seed'] in seeds:
                continue
            families.add(cx['family'])
            seeds.add(cx['seed'])
            picked.append(dict(cx))
    return picked


def write_counterexample_csv(cxs: Sequence[Mapping[str, Any]], path: Path) -> None:
    """One row per counterexample (seed, class, swept parameters, outcome)."""
    keys = ('controller', 'family', 'seed', 'class', 'speed', 'angle_deg', 'miss',
            't_conflict', 'rho_min', 'tau_min', 't_enter', 'collided', 'max_abs_u_ca')
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open('w', newline='', encoding='utf-8') as fh:
        writer = csv.writer(fh)
        writer.writerow(keys)
        for cx in cxs:
            writer.writerow(['' if cx.get(k) is None else
                             f'{cx[k]:.4g}' if isinstance(cx.get(k), float) else cx[k]
                             for k in keys])


def write_json(result: CampaignResult, path: Path,
               extra: Mapping[str, Any] | None = None) -> Path:
    """Write the campaign's JSON document (:meth:`CampaignResult.to_json`'s text).

    The encounter records are written one at a time, so a campaign of 10⁶ encounters never
    holds them all as Python objects (nor the whole text) at once. ``extra`` keys follow
    ``encounters`` (the text of ``json.dumps`` of the document with them, ``indent=1``).
    """
    head = json.dumps(result.to_dict(encounters=False), indent=1, allow_nan=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open('w', encoding='utf-8') as fh:
        fh.write(head[:-2] + ',\n "encounters": [')  # head ends with '\n}'
        separator = '\n'
        for run in result.runs:
            for record in run.iter_records():
                text = json.dumps(record, indent=1, allow_nan=False)
                fh.write(separator + textwrap.indent(text, '  '))
                separator = ',\n'
        fh.write('\n ]')
        for key, value in (extra or {}).items():
            fh.write(',\n' + json.dumps({key: value}, indent=1, allow_nan=False)[2:-2])
        fh.write('\n}\n')
    return path
