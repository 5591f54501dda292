"""The threat controller over DDS equals the pure core step for step.

Scenario 1 and 2 run with the default (threat) controller in test_loop.py; here one crossing
(the side-swipe regression), one near miss and the exact tie psi = lambda (parked on the path),
where the side used to be decided by rounding.
"""

import pytest

from test_loop import assert_same_run, loop_and_core

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.mark.parametrize('name', ['harm_crossing_sideswipe', 'near_miss_crossing',
                                  'parked_exactly_on_path'])
def test_threat_controller_loop_matches_the_pure_core(name, tmp_path):
    summary, trace, core = loop_and_core(name, tmp_path)
    assert core.scenario.controller.engagement.value == 'threat'
    assert core.summary['engaged_time'] > 0.0
    assert_same_run(summary, trace, core)
    assert not summary['entered_anti_target']
    if name == 'harm_crossing_sideswipe':
        # it starts engaged: step 0's measurement (stamped 0 s) must reach the controller
        assert core.columns['engaged'][0]
