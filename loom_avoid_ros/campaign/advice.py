"""The report's advice: what the measurements mean for someone choosing gains."""

from __future__ import annotations

import collections
from collections.abc import Mapping
from typing import Any

import numpy as np

from .markdown import fmt, pct
from .results import CampaignResult
from .stats import significant

__all__ = ['advice_lines']


def advice_lines(result: CampaignResult, noisy: Mapping[str, Any] | None,
                 variants: Mapping[str, Any] | None) -> list[str]:
    """Data-driven advice lines for the report (every number computed here).

    Args:
        result: The campaign.
        noisy: The noisy-camera campaign's JSON document (without encounters), if run.
        variants: :func:`~.run.run_variants` of the campaign, if run.
    """
    doc = result.to_dict(encounters=False)
    p = doc['gains']['params']
    fam = doc['by_family']
    runs = {r.family: r for r in result.runs}
    cxs = result.counterexamples
    lines = []
    pursuit = runs.get('pursuit')
    if pursuit is not None and 'reference' in pursuit.results:
        fast = pursuit.column('speed') > p['v_r_max']

        def rate(name: str, sub: np.ndarray) -> str:
            hit = pursuit.results[name].entered_anti_target
            return pct(float(np.mean(hit[sub]))) if sub.any() else 'n/a'

        lines.append(
            '**Do not count on the guarantee against obstacles faster than your robot that '
            f'keep coming.** Against the {int(fast.sum())} pursuers faster than V_r,max = '
            f'{p["v_r_max"]:g} m/s, even the full-information reference enters T in '
            f'{rate("reference", fast)} (the node\'s controller: {rate("node", fast)}); '
            f'against the {int((~fast).sum())} slower ones, {rate("reference", ~fast)} '
            f'(node: {rate("node", ~fast)}). The sufficient conditions hold with V_o,max = '
            f'{p["v_o_max"]:g} m/s > V_r,max, but a robot that slow cannot stay out of T '
            'when a faster obstacle turns toward it at psi_dot_o,max: read the theorem as '
            'needing V_o,max <= V_r,max, or an obstacle that does not pursue. (A pursuer only '
            'slightly faster is "avoidable" here because the run is finite: fleeing delays '
            'the catch beyond the end of the run.)')
    node_cx = collections.Counter(c['class'] for c in cxs if c['controller'] == 'node')
    paper_cx = collections.Counter(c['class'] for c in cxs if c['controller'] == 'paper')
    node_fams = collections.Counter(c['family'] for c in cxs if c['controller'] == 'node'
                                    and c['class'] in ('law', 'actuator limits'))
    if node_cx:
        worst = ', '.join(f'{f} ({k})' for f, k in node_fams.most_common())
        lines.append(
            f"**Where the node's controller fails although escape was possible** "
            f'({node_cx["law"] + node_cx["actuator limits"]} encounters: {worst or "none"}), '
            f'{node_cx["law"]} still fail with ideal actuators -- the law and its controller '
            f'layer, not the Jackal, are the limit there -- and {node_cx["actuator limits"]} '
            'are rescued by ideal actuators (turn-rate saturation and acceleration limits). For '
            f'the law as printed the split is {paper_cx["law"]} / {paper_cx["actuator limits"]}.'
            ' Replay the files in `config/counterexamples/` to see how.')
    made_worse = {}
    for name in ('node', 'paper'):
        made_worse[name] = collections.Counter()
        for family, run in runs.items():
            hit = run.results[name].entered_anti_target
            base = run.results['none'].entered_anti_target
            if np.any(hit & ~base):
                made_worse[name][family] = int(np.count_nonzero(hit & ~base))
    if made_worse['node'] or made_worse['paper']:
        lines.append(
            '**Avoidance can cause the conflict.** In '
            f'{sum(made_worse["node"].values())} encounters the node\'s controller enters T '
            'where no avoidance at all would not have ('
            + (', '.join(f'{f} {k}' for f, k in made_worse['node'].most_common()) or 'none')
            + f'); the law as printed in {sum(made_worse["paper"].values())} ('
            + (', '.join(f'{f} {k}' for f, k in made_worse['paper'].most_common()) or 'none')
            + '): the manoeuvre takes the robot into the path of an obstacle that would have '
            "missed it. The campaign JSON (`--json`) has every encounter's outcome under "
            'every controller, to find them.')
    node_agg, paper_agg = doc['controllers']['node'], doc['controllers']['paper']
    lines.append(
        '**Budget for saturation.** In the encounters it keeps out of T the law as printed '
        f'peaks at a median {fmt(paper_agg["max_abs_u_ca_outside_T"]["p50"], ".1f")} rad/s '
        f'(p99 {fmt(paper_agg["max_abs_u_ca_outside_T"]["p99"], ".0f")} rad/s) and the node\'s '
        f'controller at {fmt(node_agg["max_abs_u_ca_outside_T"]["p50"], ".1f")} rad/s (p99 '
        f'{fmt(node_agg["max_abs_u_ca_outside_T"]["p99"], ".0f")} rad/s); the Jackal turns at '
        '4 rad/s. The theorem assumes the full command is applied; on your robot it is '
        'clipped, so check how much of the engaged time is saturated (table) before trusting '
        'small margins.')
    better = [f for f in doc['families'] if significant(fam[f]['node'], fam[f]['paper']) < 0]
    worse = [f for f in doc['families'] if significant(fam[f]['node'], fam[f]['paper']) > 0]
    lines.append(
        '**Do not run the law as printed.** Always on, with the raw sign of psi - lambda and '
        "the tracking law's speed, it enters T in "
        f'{pct(paper_agg["anti_target_rate"])} of all encounters against '
        f'{pct(node_agg["anti_target_rate"])} for the node\'s controller (hysteresis '
        "engagement on the loom, held side, flee at V_r,max); the node's controller is"
        + (f' significantly better in all {len(better)} families' if len(better) == len(
            doc['families']) else f' significantly better in {len(better)} of '
            f'{len(doc["families"])} families' + (f' ({", ".join(better)})' if better else ''))
        + (f' and significantly worse in {", ".join(worse)}' if worse else '')
        + ' (disjoint 95 % intervals). It also leaves the mission alone when nothing '
        'approaches, which the always-on law does not (tracking error in the table).')
    if variants:
        rows = variants['rows']
        base = rows.get('node controller (default)')
        if base:
            sig = {name: significant(row['all'], base['all']) for name, row in rows.items()
                   if row is not base}
            helps = [n for n, v in sig.items() if v < 0]
            hurts = [n for n, v in sig.items() if v > 0]
            flat = [n for n, v in sig.items() if v == 0]
            lines.append(
                '**Controller layer and gains.** Against the default '
                f'({pct(base["all"]["anti_target_rate"])} entering T on these '
                f'{base["all"]["n"]} encounters), '
                + ('; '.join(f'"{n}" {pct(rows[n]["all"]["anti_target_rate"])}'
                             for n in hurts) + ' do significantly worse' if hurts
                   else 'no variant does significantly worse')
                + ('; ' + '; '.join(f'"{n}" {pct(rows[n]["all"]["anti_target_rate"])}'
                                    for n in helps) + ' do significantly better' if helps
                   else '; none does significantly better')
                + (f'; the others ({", ".join(flat)}) are within the noise of this sample'
                   if flat else '') + '.'
                + (" Keep the flee-at-V_r,max speed policy: slowing down as the paper's "
                   'tracking law does while pushed off the path costs safety.'
                   if "speed: the tracking law's" in hurts else '')
                + ' A smaller assumed V_o,max shrinks the set of obstacles the theorem '
                'covers; it does not make the robot safer against faster ones.')
    if noisy:
        node_noisy = noisy['controllers']['node']['anti_target_rate']
        lines.append(
            "**Test with your camera.** Through the noisy, delayed camera the node's "
            f'controller enters T in {pct(node_noisy)} of the re-run encounters (table '
            'above, same encounters through the ideal camera alongside); measure your own '
            'noise, delay and dropout rate and re-run the campaign with them.')
    lines.append(
        '**Re-run this for your robot.** Put your gains in a params file (as '
        '`config/jackal.yaml`) and run `python -m loom_avoid_ros campaign --family all --n 500 '
        '--params my_robot.yaml --json out/campaign.json --png out/` (a few minutes), or this '
        'whole report with `python -m loom_avoid_ros report --params my_robot.yaml --out '
        'my_safety.md --figures my_figures/ --counterexamples my_counterexamples/`. '
        "`python -m loom_avoid_ros check-params my_robot.yaml` checks the theorem's "
        'sufficient conditions -- necessary for the guarantee, and, as measured here, not '
        'sufficient for your robot.')
    return lines
