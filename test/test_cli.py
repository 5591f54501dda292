"""The umbrella CLI: help, check-params, simulate, and one-line errors."""

import json
import subprocess
import sys

import yaml

from loom_avoid_ros.cli import main


def run(*args):
    return subprocess.run([sys.executable, '-m', 'loom_avoid_ros', *args], capture_output=True,
                          text=True, timeout=120)


def test_help_lists_the_commands():
    result = run('--help')
    assert result.returncode == 0
    for command in ('demo', 'simulate', 'check-params'):
        assert command in result.stdout


def test_check_params_prints_each_condition_and_passes_for_the_paper(capsys):
    assert main(['check-params']) == 0
    out = capsys.readouterr().out
    for name in ('omega', 'kgain', 'track_bound', 'accel_bound'):
        assert f'eq. {name}' in out
    assert 'margin' in out and 'all sufficient conditions hold' in out


def test_check_params_fails_on_violating_gains(tmp_path, capsys):
    path = tmp_path / 'gains.yaml'
    path.write_text(yaml.safe_dump({'avoidance': {'ros__parameters': {'omega': 1.6,
                                                                      'k': 0.9}}}))
    assert main(['check-params', str(path)]) == 1
    captured = capsys.readouterr()
    # omega enters eqs. omega and accel_bound; k enters eq. kgain
    violated = [line for line in captured.out.splitlines() if 'VIOLATED' in line]
    assert [line.split(':')[0].strip() for line in violated] == [
        'eq. omega', 'eq. kgain', 'eq. accel_bound']
    assert '3 condition(s) violated' in captured.err


def test_simulate_writes_a_summary(tmp_path):
    result = run('simulate', '--scenario', 'paper_scenario_2', '--out', str(tmp_path))
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['collided'] is False and summary['entered_anti_target'] is False
    assert summary['engagements'] >= 1


def test_bad_inputs_are_one_error_line_without_traceback(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('name: x\nduration: soon\n')
    for args in (('simulate', '--scenario', 'no_such_file.yaml'),
                 ('simulate', '--scenario', str(bad)),
                 ('check-params', str(tmp_path / 'missing.yaml'))):
        result = run(*args)
        assert result.returncode == 2, args
        assert 'Traceback' not in result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith('error: '), result.stderr
