"""
Replay a recorded graph run at full speed into a fresh MRAC node and a probe (real processes).

The run is 3000 samples (fig3_aft, 30 s at 10 ms): more than the 1000-deep queues of the MRAC's
subscriptions and the replay's publishers, so a replay that outruns them loses samples.
"""
from __future__ import annotations

import os
import signal
import subprocess

from cg_analysis.bag_run import read_bag
from cg_bringup.graph import build_params, write_params
from cg_bringup.supervisor import run_graph
from cg_common.cdr_vector import decode_joint_state
from cg_common.interfaces import FIELDS
from cg_recording.bag_reader import _read_records, BagInfo, find_mcap
from cg_testing.probe import start_probe, stop_probe
from cg_testing.recording import graph_scenario, ros_executable, stop
import numpy as np
import pytest

pytestmark = pytest.mark.graph

K_R = FIELDS['/mrac/output'].index('K_r')
TOPICS = ['/plant/state', '/reference', '/plant/applied', '/baseline/output', '/mrac/output']


def recorded(bag, topic: str) -> list[bytes]:
    """Return the messages of ``topic`` in ``bag``, in file order."""
    path = find_mcap(bag)
    return [bytes(data) for t, _, _, data in _read_records(path, BagInfo(bag, path, False))
            if t == topic]


def by_stamp(messages: list[bytes]) -> dict[int, np.ndarray]:
    out = {}
    for data in messages:
        t_ns, _, values = decode_joint_state(data)
        assert t_ns not in out, f'two answers stamped {t_ns}'
        out[t_ns] = np.array(values)
    return out


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    """Record a complete run of 3000 lock-step samples of the real graph."""
    base = tmp_path_factory.mktemp('replay_source')
    scenario = graph_scenario().replace(duration_s=30.0)
    bag = base / 'bag'
    code = run_graph(scenario, record=bag, log_dir=base / 'logs', timeout_s=240.0)
    assert code == 0, f'graph run failed; logs in {base / "logs"}'
    run = read_bag(bag)
    n = scenario.n_steps
    assert run.info.missing == {} and run.info.counts['/mrac/output'] == n, run.info.counts
    return bag, scenario


def run_replay(bag, *args: str) -> subprocess.CompletedProcess:
    proc = subprocess.run([ros_executable('cg_recording', 'replay'), str(bag), *args],
                          capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert 'Traceback' not in proc.stderr, proc.stderr
    return proc


def replay_into_mrac(tmp_path, bag, scenario, replay_args, *sets: str):
    """Fresh mrac_node (the run's parameters + ``sets``) + probe on /mrac/output + replay."""
    params = write_params(build_params(scenario=scenario, sets=sets), tmp_path / 'params.yaml')
    mrac = subprocess.Popen([ros_executable('cg_mrac', 'mrac_node'), '--ros-args', '-r',
                             '__node:=mrac', '--params-file', str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    out = tmp_path / 'answers.pkl'
    probe = None
    try:
        probe = start_probe(out, ['/mrac/output'], wait_publishers=True)
        proc = run_replay(bag, '--topics', '/plant/state', '/reference', *replay_args)
    finally:
        answers = stop_probe(probe, out)['/mrac/output'] if probe else []
        mrac_log = stop(mrac, signal.SIGINT)
    return proc, answers, mrac_log


@pytest.mark.parametrize('ahead', ['1', '200'])
def test_lockstep_replay_into_a_fresh_mrac_reproduces_every_sample(graph_run, tmp_path, ahead):
    bag, scenario = graph_run
    n = scenario.n_steps
    proc, answers, log = replay_into_mrac(tmp_path, bag, scenario,
                                          ['--lockstep', '/mrac/output', '--ahead', ahead])
    assert proc.returncode == 0, (proc.stderr, log)
    assert (f'/plant/state {n}, /reference {n + 1}; lock-step: {n} samples answered, 1 '
            'incomplete samples sent without waiting') in proc.stdout, proc.stdout
    want = by_stamp(recorded(bag, '/mrac/output'))
    got = by_stamp(answers)
    assert len(answers) == n and set(got) == set(want), (len(answers), log)
    for t_ns, values in want.items():
        np.testing.assert_array_equal(got[t_ns], values, err_msg=f't = {t_ns} ns')


def test_full_speed_replay_delivers_every_message(graph_run, tmp_path):
    """--rate 0 never outruns a subscriber that keeps everything: no message is lost."""
    bag, _ = graph_run
    out = tmp_path / 'probe.pkl'
    probe = start_probe(out, TOPICS)
    try:
        proc = run_replay(bag, '--topics', *TOPICS, '--rate', '0', '--wait-subscribers', '1')
    finally:
        got = stop_probe(probe, out)
    assert proc.returncode == 0, proc.stderr
    for topic in TOPICS:
        want = recorded(bag, topic)
        assert f'{topic} {len(want)}' in proc.stdout, proc.stdout
        assert got[topic] == want, (topic, len(got[topic]), len(want))  # the recorded bytes
    assert '--rate 0 is paced by acknowledgements (every 100 messages' in proc.stderr


def test_lockstep_replay_with_other_gains_changes_u_ad(graph_run, tmp_path):
    bag, scenario = graph_run
    proc, answers, log = replay_into_mrac(tmp_path, bag, scenario,
                                          ['--lockstep', '/mrac/output'],
                                          'mrac.gamma_z=10.0', 'mrac.gamma_r=10.0')
    assert proc.returncode == 0, (proc.stderr, log)
    want, got = by_stamp(recorded(bag, '/mrac/output')), by_stamp(answers)
    assert set(got) == set(want)
    k_r_rec = np.array([want[t][K_R] for t in sorted(want)])
    k_r_new = np.array([got[t][K_R] for t in sorted(want)])
    assert np.max(np.abs(k_r_new)) < np.max(np.abs(k_r_rec))  # slower adaptation
    assert not np.array_equal(k_r_new, k_r_rec)


def test_a_lockstep_answer_that_never_comes_is_exit_4(graph_run, tmp_path):
    """Only /plant/state: the MRAC waits for /reference and never answers sample 1."""
    bag, scenario = graph_run
    params = write_params(build_params(scenario=scenario), tmp_path / 'params.yaml')
    mrac = subprocess.Popen([ros_executable('cg_mrac', 'mrac_node'), '--ros-args', '-r',
                             '__node:=mrac', '--params-file', str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        proc = run_replay(bag, '--topics', '/plant/state', '--lockstep', '/mrac/output',
                          '--lockstep-timeout-s', '2')
    finally:
        stop(mrac, signal.SIGINT)
    assert proc.returncode == 4, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        'replay: error: --lockstep /mrac/output: no answer stamped 0 s (sample 1 of 3000) '
        'within 2 s'), proc.stderr
    assert 'sent 1 messages' in proc.stdout and '/plant/state 1' in proc.stdout
