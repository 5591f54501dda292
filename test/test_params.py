"""The theorem's sufficient conditions, checked against the paper's own numbers."""

import math

import pytest

from loom_avoid_ros.core import PAPER_PARAMS, AvoidanceParams, ParameterError


def names(params):
    return [c.name for c in params.conditions() if not c.holds]


def test_paper_parameters_satisfy_every_condition():
    assert PAPER_PARAMS.violations() == []
    assert [c.name for c in PAPER_PARAMS.conditions()] == [
        'omega', 'kgain', 'track_bound', 'accel_bound']


def test_paper_numbers():
    p = PAPER_PARAMS
    conditions = {c.name: c for c in p.conditions()}
    assert p.gamma == pytest.approx(6.2916, abs=5e-5)
    # eq. omega: omega must exceed r + (0.5 + 2.0) pi / 6.3 = 1.7467
    assert conditions['omega'].bound == pytest.approx(1.7467, abs=5e-5)
    # eq. accel_bound: beta^2 omega / (gamma pi) = 3.514
    assert conditions['accel_bound'].bound == pytest.approx(3.514, abs=5e-4)
    # eq. track_bound: min(beta^2 omega / (V_r,max gamma), beta) = min(22.08, 6.3) = 6.3
    assert conditions['track_bound'].bound == pytest.approx(6.3)
    # eq. kgain with k = 1: (gamma/beta)^2 (2.0 * 0.5 + a_o) <= 1  <=>  a_o <= 0.0027
    a_o_limit = 1.0 / (p.gamma / p.beta) ** 2 - 1.0
    assert a_o_limit == pytest.approx(0.0027, abs=5e-5)
    assert p.replace(a_o_max=0.0026).violations() == []
    assert names(p.replace(a_o_max=0.0028)) == ['kgain']


@pytest.mark.parametrize('change, violated', [
    ({'omega': 1.7466}, 'omega'),
    ({'r': 0.51}, 'omega'),                 # r enters eq. omega only
    ({'k': 0.99}, 'kgain'),
    ({'psi_dot_o_max': 0.51}, 'kgain'),
    ({'u_tr_max': 6.3}, 'track_bound'),     # strict inequality
    ({'a_r_max': 3.52}, 'accel_bound'),
])
def test_one_parameter_past_its_bound_violates_exactly_that_condition(change, violated):
    params = PAPER_PARAMS.replace(**change)
    assert names(params) == [violated]
    (text,) = params.violations()
    assert f'eq. {violated}' in text and 'VIOLATED' in text


def test_margins_are_signed_distances():
    for c in PAPER_PARAMS.conditions():
        assert c.margin > 0
    bad = {c.name: c for c in PAPER_PARAMS.replace(omega=1.7).conditions()}
    assert bad['omega'].margin == pytest.approx(1.7 - bad['omega'].bound)


def test_u_bound_as_printed():
    p = PAPER_PARAMS
    big_l = (0.5 + 2.0) / 0.5
    inner = 1.0 * (1 / 0.5) ** 2 + 0.5 * big_l / (0.5 + (0.2 + 2.0) * math.pi / 6.3)
    expected = p.gamma ** 2 / 6.3 * inner + 2 * p.gamma ** 2 / (0.2 * 0.5) + big_l
    assert p.los_rate_bound == pytest.approx(5.0)
    assert p.u_max_bound() == pytest.approx(expected)
    assert p.u_max_bound() == pytest.approx(831.65, abs=0.01)


@pytest.mark.parametrize('field, value', [
    ('tau_safe', -0.5), ('tau_safe', 0.0), ('r', float('nan')), ('beta', float('inf')),
    ('a_o_max', -0.1), ('v_o_max', 0.0), ('k', 'one'), ('omega', True),
])
def test_non_physical_values_raise_naming_the_field(field, value):
    with pytest.raises(ParameterError) as info:
        AvoidanceParams(**{field: value})
    assert info.value.field == field
    assert field in str(info.value)
    assert isinstance(info.value, ValueError)


def test_speed_range_must_be_ordered():
    with pytest.raises(ParameterError, match='v_r_min'):
        AvoidanceParams(v_r_min=0.5, v_r_max=0.5)


def test_from_mapping_rejects_unknown_keys_and_names_the_source():
    with pytest.raises(ParameterError, match='unknown avoidance parameter in my.yaml'):
        AvoidanceParams.from_mapping({'gama': 1.0}, 'my.yaml')
    with pytest.raises(ParameterError, match=r'tau_safe.*my\.yaml'):
        AvoidanceParams.from_mapping({'tau_safe': -1.0}, 'my.yaml')
    assert AvoidanceParams.from_mapping(PAPER_PARAMS.as_dict()) == PAPER_PARAMS


def test_config_holds_the_papers_experiment_parameters():
    from pathlib import Path

    from loom_avoid_ros.core import ControllerConfig, TrackingGains
    from loom_avoid_ros.core.config import load_law

    path = Path(__file__).resolve().parents[1] / 'config' / 'jackal.yaml'
    law, controller, tracking, _ = load_law(path)
    assert law == PAPER_PARAMS
    assert (law.beta, law.omega, law.k, law.r, law.tau_safe) == (6.3, 1.75, 1.0, 0.5, 0.5)
    assert (law.v_o_max, law.psi_dot_o_max, law.u_tr_max) == (2.0, 0.5, 1.0)
    assert (law.v_r_min, law.v_r_max, law.a_r_max) == (0.2, 0.5, 3.5)
    assert tracking == TrackingGains(k_heading=3.0, k_speed=1.5)
    assert controller == ControllerConfig()            # the measured defaults, 4 rad/s limit
    assert controller.turn_rate_limit == 4.0
