"""Campaigns in chunks and in worker processes give the serial run's results exactly."""

import dataclasses

import pytest

from loom_avoid_ros.campaign import NOISY_CAMERA
from loom_avoid_ros.campaign.run import run_campaign, run_variants
from loom_avoid_ros.campaign.settings import CampaignSettings
from loom_avoid_ros.core import LoomAvoidError


def comparable(result):
    """The result's document without what differs from run to run (times, timing)."""
    doc = result.to_dict()
    for key in ('created', 'wall_time', 'timing'):
        doc.pop(key)
    return doc


@pytest.mark.slow
def test_workers_and_chunks_do_not_change_any_result():
    # Small on purpose (CI time; the ideal re-check at 500 Hz is most of it): 4 encounters of
    # 6 s in chunks of 1 over 2 workers, 2 of them counterexamples whose ideal re-check runs
    # in a worker, the variants (one encounter per family, 16 runs) over 2 workers.
    settings = CampaignSettings(seed=9, n=2, duration=6.0, t_conflict=(3.0, 3.0),
                                families=('near-miss', 'pursuit'),
                                controllers=('none', 'node', 'reference'))
    serial = run_campaign(settings)
    parallel = run_campaign(settings, workers=2, chunk=1)
    assert comparable(parallel) == comparable(serial)
    assert serial.counterexamples, 'seed 9 has counterexamples (ideal re-check in chunks)'
    assert (run_variants(parallel, 1, workers=2, chunk=1) == run_variants(serial, 1))
    # ... through the noisy camera too (per-encounter noise streams)
    noisy = dataclasses.replace(settings, families=('random', 'near-miss'),
                                perception=dict(NOISY_CAMERA), controllers=('none', 'node'),
                                ideal_check=False)
    assert (comparable(run_campaign(noisy, workers=2, chunk=2))
            == comparable(run_campaign(noisy)))


def test_workers_and_chunk_are_validated():
    settings = CampaignSettings(n=2, duration=12.0, families=('head-on',))
    with pytest.raises(LoomAvoidError):
        run_campaign(settings, workers=0)
    with pytest.raises(LoomAvoidError):
        run_campaign(settings, chunk=0)
