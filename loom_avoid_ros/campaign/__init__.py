"""Safety campaign: measure where the avoidance guarantee holds (``campaign`` and ``report``).

``python -m loom_avoid_ros campaign --family F --n N --seed S --json OUT [--png DIR]`` samples N
encounters of a family (obstacle speed swept up to V_o,max, approach angle, miss distance and
conflict time swept), runs them through the batch simulator with several controllers -- no
avoidance, the paper's law as printed, the controller the nodes run, the hysteresis controller
(fixed tuning, the nodes' default until their controller was redesigned) and a full-information
reference -- and writes per-controller rates, per-encounter outcomes (each with the seed that
regenerates it), plots, and every counterexample to the theorem as a replayable scenario YAML.
``python -m loom_avoid_ros report`` runs it over every family (and again through a noisy,
delayed camera) and writes ``docs/safety.md`` with its figures.

Modules, in the order data flows through them:

* :mod:`.settings` -- what a campaign samples and runs (:class:`~.settings.CampaignSettings`),
  the gains (:class:`~.settings.Law`) and the controllers compared;
* :mod:`.sampling` -- each encounter's seed, swept parameters and scenario;
* :mod:`.run` -- the batch runs (:func:`~.run.run_campaign`, :func:`~.run.run_variants`);
* :mod:`.executors` -- where their chunks run: here, local processes or a dask cluster;
* :mod:`.stats` -- rates with Wilson intervals, quantiles, harm;
* :mod:`.results` -- :class:`~.results.CampaignResult` and its JSON document;
* :mod:`.export` -- counterexample scenario files and CSV;
* :mod:`.figures` -- the PNG figures (matplotlib);
* :mod:`.report` -- the Markdown of ``docs/safety.md``;
* :mod:`.cli` -- the two commands (imports nothing heavy until a command runs).

This package's ``__init__`` holds only the names the command line needs (stdlib only), so
``python -m loom_avoid_ros campaign --help`` stays fast.
"""

from __future__ import annotations

__all__ = ['FAMILIES', 'MULTI_FAMILIES', 'ALL_FAMILIES', 'HARMLESS_FAMILIES', 'CONTROLLERS',
           'CONTROLLER_TITLES', 'NOISY_CAMERA']

FAMILIES = ('head-on', 'crossing', 'overtaking', 'zig-zag', 'pursuit', 'random', 'near-miss',
            'passing')
"""Encounter families (the same as ``core.encounters.FAMILIES``, without importing numpy)."""

MULTI_FAMILIES = ('crowd', 'pair')
"""Families with several obstacles (:mod:`.multi_families`): ``crowd`` (2-5 obstacles from
random directions and speeds) and ``pair`` (two simultaneous threats from opposite sides)."""

ALL_FAMILIES = FAMILIES + MULTI_FAMILIES
"""Every family a campaign can run (new ones go at the end: seeds derive from the index)."""

HARMLESS_FAMILIES = ('near-miss', 'passing')
"""Families where no avoidance stays outside T by construction: every T entry is harm."""

CONTROLLERS = ('none', 'paper', 'node', 'hysteresis', 'reference')
"""Controllers compared on the same encounters."""

CONTROLLER_TITLES = {
    'none': 'no avoidance',
    'paper': "paper's law as printed",
    'node': 'controller the nodes run',
    'hysteresis': 'hysteresis controller (fixed)',
    'reference': 'full-information reference',
}
"""Human-readable name of each controller."""

NOISY_CAMERA = {'los_noise_std': 0.01, 'los_rate_noise_std': 0.02, 'loom_noise_std': 0.05,
                'delay': 0.06, 'dropout': 0.05}
"""The realistic camera of ``paper_scenario_1_noisy`` ([rad], [rad/s], [1/s], [s], [1])."""
