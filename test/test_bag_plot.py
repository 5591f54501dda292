"""plot: the figures are written, and what they draw is the bag's data (not pixels)."""

import json
from pathlib import Path
import shutil

import numpy as np
import pytest

from loom_avoid_ros.cli import main
from loom_avoid_ros.bag.data import RunData, run_parameters
from loom_avoid_ros.bag.plot import build_figures, engaged_intervals
from loom_avoid_ros.bag.read import open_bag
from loom_avoid_ros.bag.record import BagWriter
from loom_avoid_ros.core.errors import BagError

ROOT = Path(__file__).resolve().parents[1]
BAG = ROOT / 'bags' / 'paper_scenario_1'
SUMMARY = json.loads((ROOT / 'bags' / 'paper_scenario_1.summary.json').read_text())
PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def drawn():
    bag = open_bag(BAG)
    run = RunData(bag)
    figures, skipped = build_figures(run, run_parameters(bag))
    return run, figures, skipped


def line(ax, gid):
    found = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert found, f'no line {gid!r} in {[ln.get_gid() for ln in ax.get_lines()]}'
    return found


def test_all_three_figures_are_built(drawn):
    _, figures, skipped = drawn
    assert set(figures) == {'trajectories', 'time_histories', 'perception'} and not skipped


def test_trajectories_draw_the_recorded_paths(drawn):
    run, figures, _ = drawn
    ax = figures['trajectories'].axes[0]
    robot, obstacle = run.poses('robot'), run.poses('obstacle')
    (r,) = line(ax, 'robot')
    np.testing.assert_array_equal(r.get_xdata(), robot.x)
    np.testing.assert_array_equal(r.get_ydata(), robot.y)
    (o,) = line(ax, 'obstacle')
    np.testing.assert_array_equal(o.get_xdata(), obstacle.x)
    (d,) = line(ax, 'desired')
    np.testing.assert_array_equal(d.get_xdata(), run.target()['x'])
    # the data range on the axes covers both paths
    x0, x1 = ax.get_xlim()
    assert x0 <= min(robot.x.min(), obstacle.x.min()) and x1 >= max(robot.x.max(),
                                                                    obstacle.x.max())
    # one highlighted stretch per engagement; time marks at the same instants on both paths
    assert len(line(ax, 'engaged')) == SUMMARY['engagements'] >= 2
    (rm,), (om,) = line(ax, 'robot_marks'), line(ax, 'obstacle_marks')
    assert len(rm.get_xdata()) == len(om.get_xdata()) == 10  # every 2 s over 20 s
    np.testing.assert_array_equal(rm.get_xdata(), robot.x[np.arange(10) * 100])
    circle = [p for p in ax.patches if p.get_gid() == 'safety_circle']
    assert len(circle) == 1 and circle[0].get_radius() == 0.5
    (closest,) = line(ax, 'closest')
    gap = np.hypot(*np.diff(np.c_[closest.get_xdata(), closest.get_ydata()], axis=0)[0])
    assert gap == pytest.approx(SUMMARY['rho_min'], rel=1e-9)
    assert ax.get_xlabel() == 'x [m]' and ax.get_ylabel() == 'y [m]'


def test_time_histories_draw_u_ca_range_and_ttc_with_their_thresholds(drawn):
    run, figures, _ = drawn
    ax_u, ax_rho, ax_ttc = figures['time_histories'].axes
    (u,) = line(ax_u, 'u_ca')
    np.testing.assert_array_equal(u.get_ydata(), run.debug('u_ca')['value'])
    assert np.max(np.abs(u.get_ydata())) == pytest.approx(SUMMARY['max_abs_u_ca'])
    assert u.get_xdata()[0] == 0.0 and u.get_xdata()[-1] == pytest.approx(19.98)
    assert {tuple(ln.get_ydata()) for ln in line(ax_u, 'turn_rate_limit')} == {(4.0, 4.0),
                                                                               (-4.0, -4.0)}
    (rho,) = line(ax_rho, 'rho')
    assert np.min(rho.get_ydata()) == pytest.approx(SUMMARY['rho_min'], rel=1e-12)
    (r,) = line(ax_rho, 'r')
    assert tuple(r.get_ydata()) == (0.5, 0.5)
    (ttc,) = line(ax_ttc, 'ttc')
    assert np.nanmin(ttc.get_ydata()) == pytest.approx(SUMMARY['tau_min'], rel=1e-12)
    (tau,) = line(ax_ttc, 'tau_safe')
    assert tuple(tau.get_ydata()) == (0.5, 0.5)
    assert ax_ttc.get_ylim()[0] == 0.0
    # engaged intervals shaded on all three, matching the recorded engagement
    engaged = run.debug('engaged')
    expected = engaged_intervals(engaged['t_ns'] * 1e-9, engaged['value'], 0.02)
    assert len(expected) == SUMMARY['engagements'] >= 2
    total = sum(b - a for a, b in expected)
    assert total == pytest.approx(SUMMARY['engaged_time'])
    for ax in (ax_u, ax_rho, ax_ttc):
        spans = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]
        np.testing.assert_allclose(spans, expected, rtol=0, atol=1e-9)
    # units on every axis
    assert ax_u.get_ylabel().endswith('[rad/s]') and ax_rho.get_ylabel().endswith('[m]')
    assert ax_ttc.get_ylabel().endswith('[s]') and ax_ttc.get_xlabel() == 'time t [s]'


def test_perception_figure_draws_the_measurements(drawn):
    run, figures, _ = drawn
    ax_l, ax_a, ax_r = figures['perception'].axes
    p = run.perception()
    np.testing.assert_array_equal(line(ax_l, 'loom')[0].get_ydata(), p['loom'])
    np.testing.assert_array_equal(line(ax_a, 'los')[0].get_ydata(), p['los'])
    np.testing.assert_array_equal(line(ax_r, 'los_rate')[0].get_ydata(), p['los_rate'])
    for ax, unit in ((ax_l, '[1/s]'), (ax_a, '[rad]'), (ax_r, '[rad/s]')):
        assert ax.get_ylabel().endswith(unit)


def test_plot_command_writes_png_files(tmp_path, capsys):
    out = tmp_path / 'figs'
    assert main(['plot', str(BAG), '--out', str(out), '--dpi', '60']) == 0
    text = capsys.readouterr().out
    for name in ('trajectories', 'time_histories', 'perception'):
        data = (out / f'{name}.png').read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000, name
        assert f'wrote {out / name}.png' in text
    assert sorted(p.name for p in out.iterdir()) == ['perception.png', 'time_histories.png',
                                                    'trajectories.png']


def copy_without(src, dst, drop):
    """A copy of a bag without the topics in ``drop`` (raw bytes, same QoS and log times)."""
    bag = open_bag(src)
    with BagWriter(dst, custom_data=bag.custom_data) as w:
        channels = {name: w.add_topic(name, t.msgtype, t.offered_qos)
                    for name, t in bag.topics.items() if name not in drop}
        for topic, t, data in bag.messages(channels):
            w.write(channels[topic], t, data)
    return dst


def test_a_missing_topic_is_named_and_nothing_is_written(tmp_path):
    bag = copy_without(BAG, tmp_path / 'no_uca', {'/avoidance/u_ca'})
    with pytest.raises(BagError, match='/avoidance/u_ca is missing'):
        build_figures(RunData(open_bag(bag)), None)
    out = tmp_path / 'figs'
    assert main(['plot', str(bag), '--out', str(out)]) == 2
    assert not out.exists() or not any(out.iterdir())
    # without perception the two main figures are still complete, and the skip is said
    bag = copy_without(BAG, tmp_path / 'no_perception', {'/perception'})
    figures, skipped = build_figures(RunData(open_bag(bag)), None)
    assert set(figures) == {'trajectories', 'time_histories'}
    assert skipped == {'perception': 'topic /perception is missing'}


def test_a_partial_bag_is_drawn_as_partial(tmp_path, capsys):
    killed = tmp_path / 'killed'
    killed.mkdir()
    data = (BAG / 'bag_0.mcap').read_bytes()
    (killed / 'killed_0.mcap').write_bytes(data[:len(data) // 2])  # no metadata.yaml: unclosed
    out = tmp_path / 'figs'
    assert main(['plot', str(killed), '--out', str(out), '--figures', 'time_histories',
                 '--dpi', '50']) == 0
    captured = capsys.readouterr()
    assert 'not closed cleanly' in captured.err and 'PARTIAL' in captured.out
    bag = open_bag(killed)
    figures, _ = build_figures(RunData(bag), run_parameters(bag), ['time_histories'])
    title = figures['time_histories'].axes[0].get_title()
    assert 'PARTIAL' in title
    (u,) = line(figures['time_histories'].axes[0], 'u_ca')
    assert 0 < len(u.get_ydata()) < 1000


def test_shutil_copy_of_a_bag_plots_the_same(tmp_path):
    # a bag moved elsewhere keeps working: nothing depends on absolute paths
    copy = tmp_path / 'moved'
    shutil.copytree(BAG, copy)
    figures, _ = build_figures(RunData(open_bag(copy)), None, ['trajectories'])
    assert set(figures) == {'trajectories'}
