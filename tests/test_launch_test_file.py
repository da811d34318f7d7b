"""
The launch_testing test of the launch file (cg_bringup/test/test_cg_mrac_launch.py), run for real.

With the real tools (tests/ros2_tools.py: ../shared/ros2-jazzy-tools in .venv-ros2-tools) it
runs the way a ROS install runs it: ``colcon test`` of cg_bringup (pytest with the launch_testing
and launch_testing_ros plugins; Ubuntu 24.04's pytest 7.4) and ``launch_test FILE``
(launch_testing's own runner); both must pass every check (the active test, and the exit codes
and bag checks after the shutdown). Without launch (the pip path's venv) pytest skips it with a
reason, and refuses to skip on a sourced ROS install.
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import xml.etree.ElementTree as ElementTree

import pytest
from ros2_tools import tools_env

ROOT = Path(__file__).resolve().parents[1]
WS = ROOT / 'ros2_ws'
LAUNCH_TEST = WS / 'src' / 'cg_bringup' / 'test' / 'test_cg_mrac_launch.py'
#: The launch test's checks, each of which must have run and passed.
CHECKS = ('test_the_plant_reports_run_complete_and_exits',
          'test_every_process_of_the_graph_exited_ok',
          'test_the_bag_reads_back_as_the_in_process_run',
          'test_the_bag_holds_the_plants_run_complete_status')


def _pytest(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-q',
                           '-rs', str(LAUNCH_TEST), *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=120)


def test_pip_path_skips_it_with_a_reason_and_a_ros_install_does_not():
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DISTRO'}
    result = _pytest(env=env)
    out = result.stdout + result.stderr
    assert result.returncode == 5, out  # a module-level skip: no test collected, none failed
    assert '1 skipped' in out and 'launch tests need a ROS 2 install' in out, out
    # With ROS_DISTRO set (a sourced ROS install) a missing launch is an error, not a skip.
    result = _pytest(env={**env, 'ROS_DISTRO': 'jazzy'})
    out = result.stdout + result.stderr
    assert result.returncode != 0 and 'skipped' not in out, out


def _checks_passed(out: str) -> None:
    """Every check of the launch test ran and passed (unittest's verbose lines)."""
    for check in CHECKS:
        lines = [ln for ln in out.splitlines() if ln.startswith(f'{check} (')]
        assert lines, f'{check} did not run:\n{out[-6000:]}'
    assert out.count(' ... ok') >= len(CHECKS), out[-6000:]


@pytest.mark.graph
@pytest.mark.timeout(900)
def test_colcon_test_runs_the_launch_test_and_it_passes(tmp_path):
    env = tools_env()
    results = tmp_path / 'test_results'
    cmd = ['python', '-m', 'colcon', '--log-base', str(tmp_path / 'log'), 'test',
           '--base-paths', 'src', '--build-base', 'build-ros2-tools',
           '--install-base', 'install-ros2-tools', '--test-result-base', str(results),
           '--packages-select', 'cg_bringup', '--event-handlers', 'console_direct+',
           '--return-code-on-test-failure', '--pytest-args', '-s', str(LAUNCH_TEST)]
    done = subprocess.run(cmd, cwd=WS, env=env, capture_output=True, text=True, timeout=840)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-6000:]
    assert 'launch_testing-' in out and 'launch_testing_ros-' in out, out[-6000:]  # plugins
    suite = ElementTree.parse(results / 'cg_bringup' / 'pytest.xml').getroot().find('testsuite')
    counts = {k: int(suite.get(k)) for k in ('tests', 'failures', 'errors', 'skipped')}
    assert counts == {'tests': 1, 'failures': 0, 'errors': 0, 'skipped': 0}, counts
    _checks_passed(out)
    result = subprocess.run(['python', '-m', 'colcon', 'test-result', '--test-result-base',
                             str(results), '--verbose'], cwd=WS, env=env, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0 and '0 errors, 0 failures, 0 skipped' in result.stdout, \
        result.stdout + result.stderr


@pytest.mark.graph
@pytest.mark.timeout(900)
def test_launch_test_runs_it_and_it_passes(tmp_path):
    done = subprocess.run(['launch_test', str(LAUNCH_TEST)], cwd=tmp_path, env=tools_env(),
                          capture_output=True, text=True, timeout=840)
    out = done.stdout + done.stderr
    assert done.returncode == 0, out[-6000:]
    _checks_passed(out)
    assert 'Processes under test stopped before tests completed' not in out
