"""Pure-core closed loop on the shipped scenarios: the reference the ROS loop is held to."""

import numpy as np
import pytest

from conftest import KnownLimitError, known_limit
from loom_avoid_ros.core import ControllerConfig, load_scenario, simulate
from loom_avoid_ros.core.scenario import builtin_scenarios

SHIPPED = builtin_scenarios()
SAFE = ['paper_scenario_1', 'paper_scenario_2', 'paper_scenario_1_noisy', 'crossing_left',
        'parked_on_path', 'head_on_fast']


def run(name, **kw):
    return simulate(load_scenario(SHIPPED[name]), **kw).summary


# Regression encounters (harm_*, near_miss_*) are passes that no avoidance survives by design.
CONFLICTS = sorted(n for n in SHIPPED if not n.startswith(('harm_', 'near_miss_')))


@pytest.mark.parametrize('name', CONFLICTS)
def test_without_avoidance_every_shipped_scenario_collides(name):
    summary = run(name, avoidance=False)
    assert summary['collided'], summary
    assert summary['engaged_time'] == 0.0


@pytest.mark.parametrize('name', SAFE)
def test_with_avoidance_the_robot_stays_out_of_the_anti_target_set(name, record_property):
    summary = run(name)
    for key in ('rho_min', 'tau_min', 'engaged_time', 'max_abs_u_ca', 'engagements'):
        record_property(key, summary[key])
    assert not summary['collided'], summary
    assert not summary['entered_anti_target'], summary
    # the threat controller dodges only as far as needed: parked_on_path passes 0.93 m off
    assert summary['rho_min'] > 0.9
    assert summary['engaged_time'] > 0.0


def test_paper_scenario_2_engages_twice():
    # the hysteresis controller (the threat controller re-engages as the zig-zag turns)
    result = simulate(load_scenario(SHIPPED['paper_scenario_2']),
                      controller=ControllerConfig.preset('hysteresis'))
    engaged = result.columns['engaged']
    starts = result.columns['t'][1:][engaged[1:] & ~engaged[:-1]]
    assert result.summary['engagements'] == 2
    assert starts[0] < 1.0 and 5.0 < starts[1] < 7.0


LIMIT = ('known limit: a pursuer at 0.8 m/s (> V_r,max = 0.5 m/s), constant speed, turning at '
         "the assumed 0.5 rad/s, starting outside A -- the theorem's assumptions hold -- "
         'reaches the robot: at |psi - lambda| = pi the law can only run straight away. ')


def caught_fleeing(result, before=2.0):
    """(time T is first entered by range [s], min |psi - lambda| over ``before`` s before)."""
    c, p = result.columns, result.scenario.params
    k = int(np.argmax(c['rho'] <= p.r))
    los = np.arctan2(c['obstacle_y'] - c['robot_y'], c['obstacle_x'] - c['robot_x'])
    rel = np.abs(np.remainder(c['robot_yaw'] - los + np.pi, 2 * np.pi) - np.pi)
    return float(c['t'][k]), float(rel[max(0, k - round(before / result.scenario.dt)):k].min())


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=LIMIT + (
    'Default (threat) controller: it turns to its escape heading (about pi/2 + 0.3 rad off the '
    'LOS) at V_r,max and is caught at 8.7 s: rho_min 0.302 m, min TTC 0.85 s.'))
def test_known_limit_faster_pursuer():
    result = simulate(load_scenario(SHIPPED['pursuit_fast']))
    summary = result.summary
    # the limit, pinned: inside the assumptions, caught at 8.7 s on the escape heading
    assert summary['theorem_applies'], summary['theorem_violations']
    assert summary['rho_min'] < 0.35 and summary['tau_min'] < 1.0, summary
    t_hit, rel = caught_fleeing(result)
    assert 8.2 < t_hit < 9.2 and rel > 1.7, (t_hit, rel)
    known_limit(not summary['collided'], summary)


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=LIMIT + (
    'The hysteresis controller (the default before the threat controller): rho_min 0.002 m at '
    '15.2 s, min TTC 0.013 s, |u_ca| peak 118 rad/s, running straight away.'))
def test_known_limit_faster_pursuer_hysteresis():
    result = simulate(load_scenario(SHIPPED['pursuit_fast']),
                      controller=ControllerConfig.preset('hysteresis'))
    summary = result.summary
    assert summary['theorem_applies'], summary['theorem_violations']
    assert summary['rho_min'] < 0.01 and summary['tau_min'] < 0.05, summary
    t_hit, rel = caught_fleeing(result)
    assert 14.7 < t_hit < 15.7 and rel > 3.0, (t_hit, rel)
    known_limit(not summary['collided'], summary)


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=LIMIT + (
    'Not a saturation artefact: the law as printed, always on, raw alpha_0, 99 rad/s limit and '
    'an ideal robot at 500 Hz also collide (rho_min 0.0003 m at 9.4 s).'))
def test_known_limit_faster_pursuer_ideal_robot():
    scenario = load_scenario(SHIPPED['pursuit_fast'])
    ideal = scenario.with_changes(
        control_rate=500.0,
        robot={'start': scenario.raw['robot']['start'],
               'limits': {'v_max': 100.0, 'w_max': 1e6, 'a_max': 1e6, 'alpha_max': 1e9}},
        controller={'turn_rate_limit': 99.0, 'side_rule': 'raw', 'side_fade': 0.0,
                    'engagement': 'always', 'speed_policy': 'tracking'})
    result = simulate(ideal)
    summary = result.summary
    assert summary['theorem_applies'], summary['theorem_violations']
    assert summary['rho_min'] < 0.001, summary
    t_hit, rel = caught_fleeing(result)
    assert 8.9 < t_hit < 9.9 and rel > 3.0, (t_hit, rel)
    known_limit(not summary['collided'], summary)


def test_the_paper_law_as_printed_is_unsafe_without_a_principled_engagement():
    # The conflict-region threshold alone (TTC <= gamma/beta ~ 1 s) engages too late.
    scenario = load_scenario(SHIPPED['paper_scenario_1'])
    late = simulate(scenario, controller=scenario.controller.replace(engagement='conflict'))
    assert late.summary['collided']


@pytest.mark.xfail(strict=True, raises=KnownLimitError, reason=(
    'known limit: with a camera field of view under 360 deg, fleeing turns the obstacle out of '
    'view; perception goes stale while engaged and the fail-safe stops the robot in front of '
    'it. Paper Scenario 1: fov 270 deg rho_min 0.463 m (281 stale-perception stop steps), 180 '
    'deg 0.066 m (253 stop steps), 120 deg 0.052 m; 360 deg 2.065 m. The shipped '
    'configurations see all around (trackers); a real narrow-FOV camera needs a gimbal or a '
    'different out-of-view rule.'))
def test_known_limit_narrow_field_of_view():
    import math
    scenario = load_scenario(SHIPPED['paper_scenario_1'])
    narrow = scenario.with_changes(perception={'fov': math.radians(180.0)})
    result = simulate(narrow)
    summary = result.summary
    # the limit, pinned: the fail-safe stops the robot for stale perception, then it is hit
    from loom_avoid_ros.core.controller import Mode
    stale = int(np.count_nonzero(result.columns['mode'] == int(Mode.STOP_STALE_PERCEPTION)))
    assert stale > 100, stale
    assert summary['rho_min'] < 0.1, summary
    known_limit(not summary['collided'], summary)


def test_tracking_authority_above_the_turn_rate_limit_is_refused(tmp_path):
    from loom_avoid_ros.core import ScenarioError
    scenario = load_scenario(SHIPPED['paper_scenario_1'])
    with pytest.raises(ScenarioError, match='u_tr_max.*exceeds turn_rate_limit'):
        scenario.with_changes(params={'u_tr_max': 2.0}, controller={'turn_rate_limit': 1.5})
