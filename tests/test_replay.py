"""Replay a graph bag's /plant/state and /reference into a fresh MRAC node (separate processes)."""
from __future__ import annotations

import signal
import subprocess

import numpy as np
import pytest
from recording_fixtures import graph_bag, ros_executable, start_recorder, stop, wait_ready

from cg_bringup.bag_reader import _read_records, BagInfo, decode_joint_state, find_mcap
from cg_bringup.graph import build_params, write_params
from cg_bringup.replay_node import main as replay_main
from cg_plant.interfaces import FIELDS

pytestmark = pytest.mark.graph

K_R = FIELDS['/mrac/output'].index('K_r')


def mrac_output(bag) -> dict[int, np.ndarray]:
    """Stamp (ns) -> the /mrac/output vector, read from ``bag``."""
    path = find_mcap(bag)
    out = {}
    for topic, _, _, data in _read_records(path, BagInfo(bag, path, False)):
        if topic == '/mrac/output':
            t_ns, _, values = decode_joint_state(data)
            out[t_ns] = values.copy()
    return out


def _replay_into_mrac(tmp_path, bag, scenario, *sets: str):
    params = write_params(build_params(scenario=scenario, sets=sets), tmp_path / 'params.yaml')
    mrac = subprocess.Popen([ros_executable('cg_mrac', 'mrac_node'), '--ros-args', '-r',
                             '__node:=mrac', '--params-file', str(params)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    rec = start_recorder(tmp_path / 'replayed', topics=['/mrac/output'])
    try:
        wait_ready()
        code = replay_main([str(bag), '--topics', '/plant/state', '/reference', '--rate', '2',
                            '--wait-subscribers', '1'])
        assert code == 0
    finally:
        log = stop(rec)
        mrac_log = stop(mrac, signal.SIGINT)
    assert rec.returncode == 0, log
    return mrac_output(tmp_path / 'replayed'), mrac_log


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    bag, scenario, logs, code = graph_bag(tmp_path_factory.getbasetemp())
    assert code == 0, f'graph run failed; logs in {logs}'
    return bag, scenario


def test_replay_into_mrac_reproduces_the_recorded_u_ad(graph_run, tmp_path):
    bag, scenario = graph_run
    recorded = mrac_output(bag)
    replayed, log = _replay_into_mrac(tmp_path, bag, scenario)
    assert set(replayed) == set(recorded), log
    for t_ns, values in recorded.items():
        np.testing.assert_array_equal(replayed[t_ns], values)


def test_replay_with_other_gains_changes_u_ad(graph_run, tmp_path):
    bag, scenario = graph_run
    recorded = mrac_output(bag)
    replayed, log = _replay_into_mrac(tmp_path, bag, scenario, 'mrac.gamma_z=10.0',
                                      'mrac.gamma_r=10.0')
    assert set(replayed) == set(recorded), log
    k_r_rec = np.array([recorded[t][K_R] for t in sorted(recorded)])
    k_r_new = np.array([replayed[t][K_R] for t in sorted(recorded)])
    assert np.max(np.abs(k_r_new)) < np.max(np.abs(k_r_rec))  # slower adaptation
    assert not np.array_equal(k_r_new, k_r_rec)


def test_replay_rejects_unknown_topics(graph_run, capsys):
    bag, _ = graph_run
    assert replay_main([str(bag), '--topics', '/nope']) == 2
    assert "no topic(s) ['/nope']" in capsys.readouterr().err
