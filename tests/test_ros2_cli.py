"""
The real ``ros2`` CLI against the graph, with the commands of README.md and docs/ros-install.md.

(tests/ros2_tools.py: ../shared/ros2-jazzy-tools; skipped without it.) Each node is started by
hand with ``ros2 run ... --ros-args --params-file "$PARAMS"`` (``PARAMS`` from ``ros2 pkg
prefix cg_bringup``), one terminal each, and compared with what the docs promise:

- ``ros2 run``: a recorder started before the plant (``-p wait_for:=recorder``) loses nothing:
  every sample from step 0, the run equal to ``simulate()``; Ctrl-C ends every node with 0;
- ``ros2 param set/get/describe``: live values, an integer for a double is the double, and the
  refusals of docs/ros-install.md (out of range, read-only, wrong type) name the reason;
  ``ros2 param dump`` is the tuning in force and ``ros2 param load`` puts it back;
- ``ros2 service call``: /mrac/set_adaptation holds the gains, /mrac/reset_gains zeroes them,
  seen on ``ros2 topic echo /mrac/output --once`` (the documented fields, this run's id);
- ``ros2 topic pub /reference`` with ``reference:=false``: the controllers fly the user's r;
- the CLI's daemon is stopped at the end (``ros2 daemon stop``).
"""
from __future__ import annotations

from pathlib import Path
import time

from cg_common.interfaces import FIELDS
from cg_sim.scenario import Scenario
from cg_sim.simulator import simulate
from graph_helpers import bag_columns
import numpy as np
import pytest
from ros2_tools import ros2, stop_daemon, Terminal, tools_env, tools_source
import yaml

pytestmark = [pytest.mark.graph, pytest.mark.slow]

START_S = 180.0
NODES = (('cg_plant', 'reference_node'), ('cg_baseline', 'baseline_node'),
         ('cg_mrac', 'mrac_node'))


@pytest.fixture(scope='module', autouse=True)
def daemon():
    """Stop the CLI's daemon after the module: nothing of the tests is left running."""
    yield
    if tools_source() is not None:
        stop_daemon()


def _params() -> str:
    prefix = ros2('pkg', 'prefix', 'cg_bringup').stdout.strip()
    path = Path(prefix) / 'share' / 'cg_bringup' / 'config' / 'cg_mrac.yaml'
    assert path.is_file(), path
    return str(path)


def _run(tmp_path: Path, package: str, executable: str, *ros_args: str) -> Terminal:
    return Terminal(tmp_path / f'{executable}.log',
                    ['ros2', 'run', package, executable, '--ros-args', *ros_args], cwd=tmp_path)


def _stop(terminals: list[Terminal], timeout_s: float = 60.0) -> dict[str, int]:
    """Ctrl-C in every terminal; return each command's exit code."""
    for term in terminals:
        if term.proc.poll() is None:
            term.ctrl_c()
    return {term.argv[3]: term.wait(timeout_s) for term in terminals}


@pytest.mark.timeout(600)
def test_ros2_run_every_node_by_hand_with_the_recorder_first(tmp_path):
    tools_env()
    params = _params()
    scenario = Scenario().replace(duration_s=2.0)
    terms = [_run(tmp_path, pkg, exe, '--params-file', params) for pkg, exe in NODES]
    terms.append(_run(tmp_path, 'cg_recording', 'recorder', '-p', 'output_dir:=bags/run1'))
    try:
        terms[-1].wait_for('recording ', START_S)
        plant = _run(tmp_path, 'cg_plant', 'plant_node', '--params-file', params,
                     '-p', 'wait_for:=recorder', '-p', 'duration_s:=2.0')
        terms.append(plant)
        assert plant.wait(START_S + 60) == 0, plant.text()[-4000:]
        assert f'run complete: {scenario.n_steps} steps' in plant.text()
        codes = _stop(terms[:-1])
    finally:
        for term in terms:
            term.close()
    assert codes == {exe: 0 for exe in ('reference_node', 'baseline_node', 'mrac_node',
                                        'recorder')}, codes
    for term in terms:
        assert 'Traceback' not in term.text(), term.text()[-4000:]
    bag = tmp_path / 'bags' / 'run1'
    for topic in ('/plant/applied', '/plant/state', '/baseline/output', '/mrac/output'):
        t, _, _ = bag_columns(bag, topic)
        np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.plant.dt_ns,
                                      err_msg=topic)  # every sample from step 0
    _, cols, _ = bag_columns(bag, '/plant/applied')
    assert np.max(np.abs(cols['alpha_true'] - simulate(scenario).alpha)) <= 1e-12


@pytest.mark.timeout(600)
def test_ros2_topic_pub_reference_flies_the_users_r_with_reference_false(tmp_path):
    tools_env()
    bag = tmp_path / 'bag'
    # README "Your own reference": the exact command, default QoS, 1 Hz.
    with Terminal(tmp_path / 'pub.log', ['ros2', 'topic', 'pub', '/reference',
                                         'sensor_msgs/msg/JointState',
                                         '{name: [r], position: [0.05]}']) as pub:
        pub.wait_for('publishing #2', 60)
        with Terminal(tmp_path / 'launch.log',
                      ['ros2', 'launch', 'cg_bringup', 'cg_mrac.launch.py', 'reference:=false',
                       f'record:={bag}', 'duration_s:=10.0']) as launch:
            code = launch.wait(START_S + 120)
            text = launch.text()
    assert code == 0, text[-6000:]
    assert [ln for ln in text.splitlines() if '[cg_mrac] ' in ln][-1].endswith(
        '[cg_mrac] run complete (plant exit code 0, EXIT_OK): stopping the other nodes'), text
    assert 'reference_node' not in text  # no reference node started
    _, ref, frames = bag_columns(bag, '/reference')
    assert len(ref['r']) >= 5 and set(ref['r']) == {0.05}, ref['r']  # only the user's
    t, cols, _ = bag_columns(bag, '/plant/applied')
    assert len(t) == 10000
    tail = cols['alpha_true'][t >= 8_000_000_000]
    assert np.all(np.abs(tail - 0.05) < 0.0025), (tail.min(), tail.max())  # within 5 % of r


@pytest.fixture(scope='module')
def graph(tmp_path_factory):
    """Start the graph by hand (ros2 run), stepping a long run; stop it with Ctrl-C."""
    tools_env()
    tmp = tmp_path_factory.mktemp('ros2_cli_graph')
    params = _params()
    terms = [_run(tmp, pkg, exe, '--params-file', params) for pkg, exe in NODES]
    terms.append(_run(tmp, 'cg_plant', 'plant_node', '--params-file', params,
                      '-p', 'duration_s:=3000.0'))
    try:
        terms[-1].wait_for('all nodes up', START_S)
        yield terms
        codes = _stop(terms)
        assert set(codes.values()) == {0}, codes
    finally:
        for term in terms:
            term.close()


def _set(node: str, name: str, value: str) -> str:
    result = ros2('param', 'set', node, name, value, check=False)
    return (result.stdout + result.stderr).strip()


def _get(node: str, name: str) -> str:
    return ros2('param', 'get', node, name).stdout.strip()


def test_ros2_param_set_get_and_the_documented_refusals(graph):
    # docs/ros-install.md "Retune live", README: an integer for a double is the double.
    assert _set('/mrac', 'gamma_z', '50') == 'Set parameter successful'
    assert _get('/mrac', 'gamma_z') == 'Double value is: 50.0'
    for node, name, value in (('/mrac', 'epsilon', '0.03'), ('/baseline', 'k_i', '0.8'),
                              ('/reference', 'amplitude_rad', '0.08'),
                              ('/plant', 'cg_s_start', '1.0')):
        assert _set(node, name, value) == 'Set parameter successful', (node, name)
        assert _get(node, name) == f'Double value is: {float(value)}', (node, name)
    assert _set('/mrac', 'adaptation_enabled', 'false') == 'Set parameter successful'
    assert _get('/mrac', 'adaptation_enabled') == 'Boolean value is: False'
    assert _set('/mrac', 'adaptation_enabled', 'true') == 'Set parameter successful'
    # Refused: out of range, read-only, wrong type; each says why, the value stays.
    refused = _set('/mrac', 'gamma_z', '-1.0')  # rclpy checks the declared range first
    assert refused == ('Setting parameter failed: Parameter gamma_z out of range Min: 0.0, '
                       'Max: 1000000.0, value: -1.0'), refused
    refused = _set('/plant', 'dt_s', '0.002')
    assert refused.startswith('Setting parameter failed') and 'read-only' in refused, refused
    assert _get('/plant', 'dt_s') == 'Double value is: 0.001'
    for wrong in ('true', 'fast'):
        refused = _set('/mrac', 'gamma_z', wrong)
        assert refused.startswith('Setting parameter failed') and 'type' in refused, refused
    assert _get('/mrac', 'gamma_z') == 'Double value is: 50.0'


def test_ros2_param_describe_shows_the_readme_row(graph):
    # README table: gamma_z, range [0, 1e+06], unit 1/(rad^2 s), live (ros2 param describe
    # prints "Read only: true" for a read-only parameter only).
    out = ros2('param', 'describe', '/mrac', 'gamma_z').stdout
    assert ('Description: Adaptation gain of the state feedback gains K_z (un-normalised '
            'laws) [1/(rad^2 s)]') in out, out
    assert 'Min value: 0.0' in out and 'Max value: 1000000.0' in out, out
    assert 'Read only' not in out, out
    out = ros2('param', 'describe', '/plant', 'dt_s').stdout
    assert 'Read only: true' in out, out


def test_ros2_param_dump_is_the_tuning_in_force_and_load_puts_it_back(graph, tmp_path):
    assert _set('/mrac', 'gamma_r', '60.0') == 'Set parameter successful'
    dump = ros2('param', 'dump', '/mrac').stdout
    (tmp_path / 'mrac_now.yaml').write_text(dump)
    values = yaml.safe_load(dump)['/mrac']['ros__parameters']
    assert values['gamma_r'] == 60.0 and values['law'] == 'paper', values
    assert _set('/mrac', 'gamma_r', '70.0') == 'Set parameter successful'
    loaded = ros2('param', 'load', '/mrac', 'mrac_now.yaml', cwd=tmp_path, check=False)
    assert _get('/mrac', 'gamma_r') == 'Double value is: 60.0', loaded.stdout + loaded.stderr


def _echo_mrac_output() -> dict:
    out = ros2('topic', 'echo', '/mrac/output', '--once', timeout=90).stdout
    msg = yaml.safe_load(out.split('\n---')[0])
    assert msg['name'] == list(FIELDS['/mrac/output']), msg['name']
    assert msg['header']['frame_id'].startswith('run-'), msg['header']
    return dict(zip(msg['name'], msg['position']))


def test_ros2_service_calls_hold_and_reset_the_gains(graph):
    values = _echo_mrac_output()
    assert values['adapting'] == 1.0 or values['in_deadzone'] == 1.0, values
    out = ros2('service', 'call', '/mrac/set_adaptation', 'std_srvs/srv/SetBool',
               '{data: false}', timeout=90).stdout
    assert 'success=True' in out, out
    out = ros2('service', 'call', '/mrac/reset_gains', 'std_srvs/srv/Trigger', timeout=90).stdout
    assert 'success=True' in out, out
    deadline = time.monotonic() + 30
    while True:  # the next samples: gains 0, held
        values = _echo_mrac_output()
        if values['K_r'] == 0.0 or time.monotonic() > deadline:
            break
    assert (values['K_alpha'], values['K_alphadot'], values['K_r']) == (0.0, 0.0, 0.0), values
    assert values['adapting'] == 0.0 and values['u_ad'] == 0.0, values
    out = ros2('service', 'call', '/mrac/set_adaptation', 'std_srvs/srv/SetBool',
               '{data: true}', timeout=90).stdout
    assert 'success=True' in out, out
    assert _get('/mrac', 'adaptation_enabled') == 'Boolean value is: True'


def test_ros2_lifecycle_disengages_and_engages_the_mrac(graph):
    """
    README "Engage / disengage": the real ``ros2 lifecycle`` CLI against the MRAC node.

    deactivate: /mrac/output carries engaged 0 and, once the 5 s fade is over, u_ad 0; activate:
    engaged 1 again. The MRAC is a lifecycle node among the graph's nodes.
    """
    assert '/mrac' in ros2('lifecycle', 'nodes').stdout.split()
    assert ros2('lifecycle', 'get', '/mrac').stdout.strip().startswith('active [3]')
    out = ros2('lifecycle', 'set', '/mrac', 'deactivate').stdout
    assert 'Transitioning successful' in out, out
    assert ros2('lifecycle', 'get', '/mrac').stdout.strip().startswith('inactive [2]')
    deadline = time.monotonic() + 60
    while True:  # the samples after the fade
        values = _echo_mrac_output()
        if (values['engaged'] == 0.0 and values['u_ad'] == 0.0) or time.monotonic() > deadline:
            break
    assert values['engaged'] == 0.0 and values['u_ad'] == 0.0, values
    out = ros2('lifecycle', 'set', '/mrac', 'activate').stdout
    assert 'Transitioning successful' in out, out
    values = _echo_mrac_output()
    assert values['engaged'] == 1.0, values
    assert ros2('lifecycle', 'get', '/mrac').stdout.strip().startswith('active [3]')
