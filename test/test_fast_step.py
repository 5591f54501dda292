"""The scalar fast path equals the array path bit for bit (controller and tracking)."""

import math
import struct

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from loom_avoid_ros.core import PAPER_PARAMS
from loom_avoid_ros.core.controller import (PRESETS, ControlInputs, ControllerConfig,
                                            controller_step)
from loom_avoid_ros.core.fast_step import (ScalarState, covers, from_arrays, scalar_step,
                                           scalar_tracking, to_arrays)
from loom_avoid_ros.core.scenario import builtin_scenarios, load_scenario
from loom_avoid_ros.core.simulate import simulate
from loom_avoid_ros.core.tracking import TrackingGains, tracking_command


def bits(x):
    """The float's bytes: equal bits, so -0.0 != 0.0 and nan == nan of the same payload."""
    return struct.pack('<d', float(x))


def same_state(a: ScalarState, b: ScalarState):
    for name in ScalarState.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        assert bits(x) == bits(y), (name, x, y)


angle = st.floats(-10.0, 10.0)
finite = st.floats(-5.0, 5.0)
wide = st.one_of(st.floats(-5.0, 5.0), st.sampled_from([0.0, -0.0, 1e-300, -1e-12]))
CONFIGS = [PRESETS['threat'], PRESETS['hysteresis'], PRESETS['paper'],
           PRESETS['threat'].replace(threat_filter=0.2, engage_hold=0.1,
                                     speed_policy='adaptive', side_flip_rate=math.inf),
           PRESETS['hysteresis'].replace(engagement='approaching', side_fade=0.0),
           PRESETS['paper'].replace(engagement='conflict', side_rule='escape'),
           PRESETS['threat'].replace(escape_cone=0.4, release_hold=0.3),
           PRESETS['threat'].replace(rear_angle=0.6, speed_policy='widen'),
           PRESETS['hysteresis'].replace(speed_policy='widen'),
           PRESETS['threat'].replace(rear_angle=0.0, escape_cone=0.3),
           PRESETS['threat'].replace(rear_angle=1.5, escape_angle=0.3),
           PRESETS['threat'].replace(side_memory=0.0),
           PRESETS['threat'].replace(side_memory=60.0, side_flip_rate=math.inf)]


@st.composite
def states(draw):
    engaged = draw(st.booleans())
    has = draw(st.booleans())
    return ScalarState(engaged, draw(st.sampled_from([1.0, -1.0])),
                       draw(st.one_of(st.just(math.inf), st.floats(0.0, 20.0))), has,
                       draw(st.floats(0.0, 20.0)) if has else -math.inf,
                       draw(st.floats(-3.0, 0.0)), draw(angle), draw(finite),
                       draw(st.floats(-3.0, 0.0)), draw(finite),
                       draw(st.one_of(st.just(math.inf), st.floats(0.0, 20.0))),
                       # the last release: never, any time (side_memory kept, expired, or a
                       # clock that went back), or not a number
                       draw(st.one_of(st.just(-math.inf), st.floats(0.0, 25.0),
                                      st.just(math.nan))))


@st.composite
def inputs(draw):
    t = draw(st.floats(0.0, 21.0))
    return ControlInputs(
        t=t, new_measurement=draw(st.booleans()), stamp=t - draw(st.floats(0.0, 0.5)),
        loom=draw(st.one_of(st.floats(-3.0, 0.0), st.just(0.0))), los=draw(angle),
        los_rate=draw(wide), heading=draw(angle), speed=draw(st.floats(-0.1, 0.6)),
        accel=draw(finite), odometry_age=draw(st.floats(0.0, 0.5)),
        u_tr=draw(st.floats(-1.0, 1.0)), v_tr=draw(st.floats(0.1, 0.5)),
        v_prev=draw(st.floats(0.0, 0.6)), dt=0.02, estop=draw(st.booleans()),
        enabled=draw(st.booleans()))


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(range(len(CONFIGS))), states(), st.lists(inputs(), min_size=1,
                                                                 max_size=6))
def test_scalar_step_equals_controller_step_on_random_states(k, state, steps):
    config = CONFIGS[k]
    assert covers(config)
    arrays = to_arrays(state)
    for step in steps:
        state, out = scalar_step(config, PAPER_PARAMS, state, step)
        arrays, ref = controller_step(config, PAPER_PARAMS, arrays, step)
        same_state(state, from_arrays(arrays))
        for name in ('v', 'omega', 'u_ca', 'u_tr'):
            assert bits(getattr(out, name)) == bits(getattr(ref, name)), (name, config)
        assert (out.engaged, out.saturated, out.mode) == (
            bool(ref.engaged), bool(ref.saturated), int(ref.mode))


@settings(max_examples=300, deadline=None)
@given(finite, finite, angle, finite, finite, st.floats(0.0, 0.6))
def test_scalar_tracking_equals_tracking_command(x, y, heading, tx, ty, v_prev):
    gains = TrackingGains()
    fast = scalar_tracking(gains, PAPER_PARAMS, x=x, y=y, heading=heading, target_x=tx,
                           target_y=ty, v_prev=v_prev, dt=0.02)
    ref = tracking_command(gains, PAPER_PARAMS, x=x, y=y, heading=heading,
                           target=np.array([tx, ty]), v_prev=v_prev, dt=0.02)
    assert [bits(v) for v in fast] == [bits(v) for v in ref]


def test_non_finite_inputs_take_the_array_path_with_its_result():
    config = PRESETS['hysteresis']
    step = ControlInputs(t=1.0, new_measurement=True, stamp=1.0, loom=-0.5, los=math.inf,
                         los_rate=math.nan, heading=0.3, speed=-PAPER_PARAMS.v_o_max,
                         accel=0.0, odometry_age=0.0, u_tr=0.0, v_tr=0.3)
    state = ScalarState(engaged=True, has_measurement=True, stamp=0.9)
    fast_state, out = scalar_step(config, PAPER_PARAMS, state, step)
    ref_state, ref = controller_step(config, PAPER_PARAMS, to_arrays(state), step)
    same_state(fast_state, from_arrays(ref_state))
    assert (out.v, out.omega, out.mode) == (float(ref.v), float(ref.omega), int(ref.mode))
    assert out.mode == 6  # STOP_INVALID_INPUT: the array path's guard, reached through it


def test_an_unknown_rule_is_not_covered():
    config = ControllerConfig()
    object.__setattr__(config, 'engagement', 'something_new')  # a rule added later
    assert not covers(config)


@pytest.mark.parametrize('preset', ['threat', 'hysteresis', 'paper'])
@pytest.mark.parametrize('name', ['paper_scenario_1', 'paper_scenario_2'])
def test_simulate_is_bit_identical_on_both_paths(monkeypatch, name, preset):
    from loom_avoid_ros.core import session

    scenario = load_scenario(builtin_scenarios()[name]).with_changes(duration=8.0)
    config = PRESETS[preset].replace(turn_rate_limit=scenario.controller.turn_rate_limit)
    fast = simulate(scenario, controller=config).columns
    monkeypatch.setattr(session.ControlLoop, '_fast_step', None)  # would fail if used
    original = session.ControlLoop.__init__

    def array_path(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.fast = False

    monkeypatch.setattr(session.ControlLoop, '__init__', array_path)
    slow = simulate(scenario, controller=config).columns
    assert fast.keys() == slow.keys()
    for key in fast:
        assert fast[key].tobytes() == slow[key].tobytes(), key
    assert fast['engaged'].any()  # the comparison covers avoidance


@pytest.mark.parametrize('changes', [dict(escape_cone=0.4), dict(rear_angle=0.6),
                                     dict(escape_cone=0.4, rear_angle=0.9)])
def test_the_escape_bands_are_the_same_on_both_paths(changes):
    # headings swept through the cone short of the escape heading (lambda + pi/2 + 0.3) and the
    # rear band beyond it: there the robot keeps tracking (u_ca = 0); both paths must agree on
    # every heading
    config = PRESETS['threat'].replace(**changes)
    inside = 0
    for heading in np.linspace(-math.pi, math.pi, 181):
        state = ScalarState(True, 1.0, math.inf, True, 0.0, -0.5, 0.0, 0.0, -0.5, 0.0, math.inf)
        step = ControlInputs(
            t=0.02, new_measurement=True, stamp=0.02, loom=-0.5, los=0.0, los_rate=0.0,
            heading=float(heading), speed=0.4, accel=0.0, odometry_age=0.0, u_tr=0.3, v_tr=0.4,
            v_prev=0.4, dt=0.02, estop=False, enabled=True)
        _, out = scalar_step(config, PAPER_PARAMS, state, step)
        _, ref = controller_step(config, PAPER_PARAMS, to_arrays(state), step)
        for name in ('v', 'omega', 'u_ca', 'u_tr'):
            assert bits(getattr(out, name)) == bits(getattr(ref, name)), (name, heading)
        inside += bool(out.engaged) and out.u_ca == 0.0
    assert inside > 5, 'the sweep reaches the band'
