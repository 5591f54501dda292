"""The camera loop over DDS (sim rendering, camera_perception, avoidance) equals the core."""

import json

import numpy as np
import pytest

from loom_avoid_ros.core import dump_scenario, load_scenario, simulate
from loom_avoid_ros.core.camera_estimation import perception_source
from loom_avoid_ros.core.scenario import builtin_scenarios
from loom_avoid_ros.demo import run_loop

pytestmark = [pytest.mark.ros, pytest.mark.slow]
SHIPPED = builtin_scenarios()
RECORDER_LOSS = 0.05  # the share of a camera bag's frames a loaded machine may lose (see below)


def assert_same_run(summary, trace, core):
    c = core.columns
    assert summary['missed_deadlines'] == 0 and summary['debug_complete']
    assert summary['perception_source'] == 'camera'
    np.testing.assert_array_equal(trace['debug_engaged'].astype(bool), c['engaged'])
    np.testing.assert_allclose(trace['v_cmd'], c['v_cmd'], rtol=0, atol=1e-9)
    np.testing.assert_allclose(trace['w_cmd'], c['w_cmd'], rtol=0, atol=1e-9)
    assert summary['rho_min'] == pytest.approx(core.summary['rho_min'], abs=1e-6)


@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_camera_demo_is_safe_and_matches_the_core(name, tmp_path):
    summary = run_loop(name, tmp_path, trace=True, perception='camera')
    scenario = load_scenario(SHIPPED[name])
    core = simulate(scenario, perception=perception_source(scenario, 'camera')[1])
    assert not summary['collided'] and not summary['entered_anti_target']
    assert_same_run(summary, np.load(tmp_path / 'trace.npz'), core)
    assert json.loads((tmp_path / 'summary.json').read_text())['perception_source'] == 'camera'


def test_a_noisy_ring_from_the_camera_section_matches_the_core(tmp_path):
    scenario = load_scenario(SHIPPED['paper_scenario_2']).with_changes(
        duration=8.0, camera={'count': 2, 'hfov_deg': 100, 'width': 320, 'height': 240,
                              'noise_std': 3.0, 'blur_sigma': 0.7, 'exposure_jitter': 0.03})
    path = dump_scenario(scenario, tmp_path / 'ring.yaml')
    summary = run_loop(str(path), tmp_path / 'out', trace=True, record=True)  # auto: camera
    core = simulate(scenario, perception=perception_source(scenario)[1])
    assert_same_run(summary, np.load(tmp_path / 'out' / 'trace.npz'), core)
    # the bag holds the PNG images; one decodes back to the image the core rendered
    import zlib
    from loom_avoid_ros.bag.read import open_bag
    from loom_avoid_ros.core.camera import CameraRig
    bag = open_bag(tmp_path / 'out' / 'bag')
    pngs = bag.decode('/camera_1/image_raw/compressed')
    # Under load the recorder loses a few PNG frames, mid-run, not only the tail (two busy
    # loops beside it on 2 cores: 1-3 of 400 frames missing in 4 runs of 4; CI once 3): at
    # most RECORDER_LOSS of them may be missing, and every frame recorded must be exact.
    assert len(pngs) >= (1 - RECORDER_LOSS) * scenario.steps
    assert pngs[0].format == 'mono8; png compressed'
    assert pngs[0].header.stamp.sec == 0 and pngs[0].header.stamp.nanosec == 0
    data = bytes(pngs[0].data)
    idat = data[data.index(b'IDAT') + 4:data.index(b'IEND') - 8]
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(240, 321)[:, 1:]
    first = CameraRig(scenario.camera, scenario.seed).render_all(
        scenario.robot_start.position_xy(), scenario.robot_start.yaw,
        scenario.obstacle_start.position_xy())
    np.testing.assert_array_equal(raw, first[1])
    # evaluate re-runs the camera pipeline from those images: the recorded commands, exactly
    from loom_avoid_ros.bag.camera_frames import _recorded, camera_frames
    from loom_avoid_ros.bag.data import RunData, run_parameters
    from loom_avoid_ros.bag.evaluate import evaluate_run
    run = RunData(bag)
    result = evaluate_run(run, run_parameters(bag))
    assert result.perception == 'camera images'
    gap = result.agreement
    assert (gap['compared_steps'] >= (1 - RECORDER_LOSS) * scenario.steps
            and gap['engaged_mismatches'] == 0)
    for key in ('omega', 'v', 'u_ca', 'u_tr'):
        assert gap[key]['max'] <= 1e-12, (key, gap[key])
    # and what it re-computes is what camera_perception published
    rerun, recorded = camera_frames(run, True), _recorded(run)
    common = np.intersect1d(rerun.t_ns, recorded.t_ns)
    assert common.size >= (1 - RECORDER_LOSS) * scenario.steps
    a = {int(t): m for t, m in zip(rerun.t_ns, rerun.measurements)}
    b = {int(t): m for t, m in zip(recorded.t_ns, recorded.measurements)}
    assert sum(a[t] is not None for t in common.tolist()) > 100
    for t in common.tolist():
        assert (a[t] is None) == (b[t] is None)
        if a[t] is not None:
            assert (a[t].los, a[t].los_rate, a[t].loom) == pytest.approx(
                (b[t].los, b[t].los_rate, b[t].loom), rel=0, abs=1e-12)


def test_two_converging_obstacles_on_the_camera_path_match_the_core(tmp_path, monkeypatch):
    # several obstacles: sim renders both, camera_perception tracks every blob and publishes
    # perception/multi (track ids), avoidance reads it with the multi-obstacle rule
    # the first 17.5 s of 22 (CI time): every engagement (the last ends at 16.9 s) and both
    # closest approaches (left 2.41 m at 12.0 s, right 1.62 m at 15.3 s); 7 tracks created
    scenario = load_scenario(SHIPPED['two_converging']).with_changes(duration=17.5)
    path = dump_scenario(scenario, tmp_path / 'two_converging_17s.yaml')
    summary = run_loop(str(path), tmp_path, trace=True, perception='camera', record=True)
    kind, camera = perception_source(scenario, 'camera')
    core = simulate(scenario, perception=camera)
    assert kind == 'camera' and camera.tracker.created == 7
    assert not summary['collided'] and not summary['entered_anti_target'], summary
    assert_same_run(summary, np.load(tmp_path / 'trace.npz'), core)
    per = {o['name']: o['rho_min'] for o in summary['per_obstacle']}
    assert per == pytest.approx({o['name']: o['rho_min'] for o in core.summary['per_obstacle']},
                                abs=1e-6)
    log = (tmp_path / 'camera_perception.log').read_text()
    assert 'Traceback' not in log
    # the bag holds perception/multi with the camera's track ids (never the obstacle names)
    from loom_avoid_ros.bag.data import RunData, run_parameters
    from loom_avoid_ros.bag.evaluate import evaluate_run
    from loom_avoid_ros.bag.read import open_bag
    from loom_avoid_ros.core.errors import BagError
    bag = open_bag(tmp_path / 'bag')
    ids = {name for m in bag.decode('/perception/multi') for name in m.name}
    # every track the core created published: the obstacles leave the view and come back
    # under new ids while the robot turns away from both
    assert ids == {f'track_{k}' for k in range(1, 8)}
    # evaluate re-runs detection and the blob tracker from the PNGs: the recorded commands
    result = evaluate_run(RunData(bag), run_parameters(bag))
    assert result.perception == 'camera images'
    gap = result.agreement
    # a loaded machine's recorder may lose a few steps' messages (RECORDER_LOSS; 1092 of 1100
    # once over all 22 s); every recorded step must agree exactly
    assert (gap['compared_steps'] >= (1 - RECORDER_LOSS) * scenario.steps
            and gap['engaged_mismatches'] == 0)
    for key in ('omega', 'v', 'u_ca', 'u_tr'):
        assert gap[key]['max'] <= 1e-12, (key, gap[key])
    assert [o['rho_min'] for o in result.summary['per_obstacle']] == pytest.approx(
        [o['rho_min'] for o in core.summary['per_obstacle']], abs=1e-6)
    # a camera bag with several obstacles and no images cannot be re-run
    from loom_avoid_ros.bag.multi import evaluate_multi_camera
    from loom_avoid_ros.bag import camera_frames as frames_module
    recorded = frames_module._recorded(RunData(bag))
    monkeypatch.setattr(frames_module, 'camera_frames', lambda run, lockstep: recorded)
    with pytest.raises(BagError, match='re-run from its images'):
        evaluate_multi_camera(RunData(bag), run_parameters(bag))
