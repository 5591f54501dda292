"""Campaigns on a dask cluster and in local processes give the serial run's results exactly;
chunks stream (a bounded window of tasks in flight), dask is imported only when asked for."""

import itertools
import json
import subprocess
import sys

import pytest
from test_campaign_workers import comparable  # one result comparison for the campaign tests

from loom_avoid_ros.campaign.executors import IN_FLIGHT_PER_WORKER, ordered_map
from loom_avoid_ros.campaign.export import write_json
from loom_avoid_ros.campaign.results import CampaignResult, SweptColumns
from loom_avoid_ros.campaign.run import run_campaign
from loom_avoid_ros.campaign.sampling import encounter_seed, sample_encounter
from loom_avoid_ros.campaign.settings import CampaignSettings
from loom_avoid_ros.core import LoomAvoidError

CLUSTER_DEADLINE = 120.0  # [s] to start the LocalCluster and to connect to it


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_dask_local_cluster_and_two_workers_give_the_serial_results():
    distributed = pytest.importorskip('distributed')
    # No ideal re-check of counterexamples (2.4 s each), and no local process pool:
    # test_campaign_workers.py runs both in chunks.
    settings = CampaignSettings(seed=5, n=6, duration=12.0, families=('head-on', 'crossing'),
                                controllers=('none', 'node'), ideal_check=False)
    serial = run_campaign(settings)
    for run in serial.runs:  # seeds depend on (campaign seed, family, index) only
        assert run.seeds == tuple(encounter_seed(5, run.family, i) for i in range(6))
        assert run.swept[5] == sample_encounter(run.family, run.seeds[5], settings,
                                                serial.law.params)
    expected = comparable(serial)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, host='127.0.0.1',
                                  timeout=CLUSTER_DEADLINE) as cluster:
        on_dask = run_campaign(settings, chunk=3, scheduler=cluster.scheduler_address)
    assert comparable(on_dask) == expected


def test_chunks_are_submitted_a_bounded_window_ahead():
    pulled = []

    def tasks():
        for i in itertools.count():
            pulled.append(i)
            yield (i, 2)

    results = ordered_map(pow, tasks(), workers=2)
    assert [next(results) for _ in range(3)] == [0, 1, 4]
    assert len(pulled) <= 3 + IN_FLIGHT_PER_WORKER * 2
    results.close()
    assert list(ordered_map(pow, [(i, 2) for i in range(5)])) == [0, 1, 4, 9, 16]


def test_scheduler_and_workers_are_validated():
    settings = CampaignSettings(n=2, duration=12.0, families=('head-on',))
    for bad in ('', '   ', 8786):
        with pytest.raises(LoomAvoidError):
            run_campaign(settings, scheduler=bad)
    with pytest.raises(LoomAvoidError):
        run_campaign(settings, workers=True)


def test_json_written_record_by_record_is_the_documents_text(tmp_path):
    settings = CampaignSettings(seed=3, n=3, duration=12.0, families=('head-on', 'near-miss'),
                                controllers=('none', 'node'))
    result = run_campaign(settings)
    path = write_json(result, tmp_path / 'campaign.json')
    assert path.read_text(encoding='utf-8') == result.to_json()
    again = CampaignResult.from_json(path.read_text(encoding='utf-8'))
    assert isinstance(again.runs[0].swept, SweptColumns)
    assert comparable(again)['encounters'] == comparable(result)['encounters']
    extra = {'noisy_camera': result.to_dict(encounters=False), 'variants': {'n': [1, None]}}
    write_json(result, path, extra)
    assert path.read_text(encoding='utf-8') == json.dumps(
        result.to_dict() | extra, indent=1, allow_nan=False) + '\n'


def test_swept_columns_are_the_swept_values():
    settings = CampaignSettings(n=4, families=('crossing',))
    from loom_avoid_ros.campaign.settings import load_law_parts

    params = load_law_parts(None).params
    swept = [sample_encounter('crossing', s, settings, params) for s in (11, 12, 13, 14)]
    cols = SweptColumns.of(swept)
    assert list(cols) == swept and cols == swept and cols[1:3] == swept[1:3]
    assert SweptColumns.concatenate([cols[:1], swept[1:]]) == cols
    assert cols != swept[:3]


def test_the_package_runs_a_campaign_without_importing_dask():
    code = ('import sys\n'
            'from loom_avoid_ros.campaign import cli\n'
            'from loom_avoid_ros.campaign.run import run_campaign\n'
            'from loom_avoid_ros.campaign.settings import CampaignSettings\n'
            'run_campaign(CampaignSettings(n=1, duration=4.0, t_conflict=(3.0, 3.5), '
            "families=('head-on',), controllers=('node',)))\n"
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'dask', 'distributed'})))\n")
    out = subprocess.run([sys.executable, '-c', 'import json\n' + code], check=True,
                         capture_output=True, text=True, timeout=120).stdout
    assert json.loads(out) == []
