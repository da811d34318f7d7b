"""
``ros2 launch cg_bringup cg_mrac.launch.py`` for real, as the docs tell users.

As README.md and docs/ros-install.md / docs/faults.md tell it, each test against what the docs
promise.

The real launch (tests/ros2_tools.py: ../shared/ros2-jazzy-tools; skipped without it) runs in a
terminal of its own; Ctrl-C is SIGINT to that terminal's process group, as a shell sends it.

- a run that completes: exit 0, ``[cg_mrac] run complete``, no false alarm (no "baseline
  lost", no reindex), every node "finished cleanly", nothing left running; the ``record:=`` bag
  is read alike by rosbags, mcap, mcap_ros2 and cg_analysis, and equals ``simulate()``;
- the baseline's death stops the launch, naming it (docs/faults.md: no flight without u_bl);
- Ctrl-C: every node ends cleanly, the bag is closed, no shutdown alarm, nothing left;
- the MRAC SIGKILLed: launch respawns it, the plant flies on u_bl alone meanwhile (the bag's
  ``mrac_ok`` 1, then 0 with ``u_ad`` 0, then 1 again), the run completes with exit 0;
- the recorder SIGKILLed: the launch stops, names it, and reindexes the bag.
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import time

from cg_analysis.bag_run import read_bag
from cg_common.interfaces import FIELDS
from cg_sim.scenario import get_scenario
from cg_sim.simulator import simulate
from graph_helpers import bag_columns
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from ros2_tools import launch_pids, Terminal, tools_env

pytestmark = [pytest.mark.graph, pytest.mark.slow]

LAUNCH = ('ros2', 'launch', 'cg_bringup', 'cg_mrac.launch.py')
NODES = ('recorder', 'reference_node', 'baseline_node', 'mrac_node', 'plant_node')
START_S = 180.0  # the graph coming up on a loaded machine (start_timeout_s is 60 s of it)
FALSE_ALARMS = ('baseline lost', 'reindex', 'ended on its own', 'ended uncleanly')


def _launch(tmp_path: Path, *arguments: str) -> Terminal:
    tools_env()  # skip here, not inside the Terminal
    return Terminal(tmp_path / 'launch.log', [*LAUNCH, *arguments], cwd=tmp_path)


def _cg_lines(text: str) -> list[str]:
    return [ln.split('[cg_mrac] ', 1)[1] for ln in text.splitlines() if '[cg_mrac] ' in ln]


def _finished_cleanly(text: str, names=NODES) -> None:
    for name in names:
        assert f'[INFO] [{name}-' in text and any(
            ln.startswith(f'[INFO] [{name}-') and 'process has finished cleanly' in ln
            for ln in text.splitlines()), f'{name} did not finish cleanly:\n{text[-6000:]}'


def _four_readers(bag: Path) -> dict[str, int]:
    """Message counts per topic, the same from rosbags, mcap, mcap_ros2 and cg_analysis."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores

    mcap = next(bag.glob('*.mcap'))
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        by_rosbags = {c.topic: c.msgcount for c in reader.connections}
        alpha_rosbags = [reader.deserialize(raw, c.msgtype).position[
            FIELDS['/plant/applied'].index('alpha_true')]
            for c, _, raw in reader.messages(
                [c for c in reader.connections if c.topic == '/plant/applied'])]
    with open(mcap, 'rb') as handle:
        summary = make_reader(handle).get_summary()
        by_mcap = {summary.channels[cid].topic: n
                   for cid, n in summary.statistics.channel_message_counts.items()}
    by_mcap_ros2: dict[str, int] = {}
    for m in read_ros2_messages(str(mcap)):
        by_mcap_ros2[m.channel.topic] = by_mcap_ros2.get(m.channel.topic, 0) + 1
    run = read_bag(bag)
    assert run.info.closed_cleanly and run.info.notices == [], run.info.notices
    assert by_rosbags == by_mcap == by_mcap_ros2, (by_rosbags, by_mcap, by_mcap_ros2)
    for topic, count in run.info.counts.items():
        assert by_rosbags.get(topic) == count, (topic, count, by_rosbags)
    # The same values: rosbags' decoder against cg_analysis's run.
    np.testing.assert_array_equal(np.array(alpha_rosbags), run.result.alpha)
    return by_rosbags


@pytest.mark.timeout(600)
def test_a_completed_run_exits_0_without_false_alarms_and_the_bag_is_simulate(tmp_path):
    bag = tmp_path / 'bags' / 'fig3_adaptive'
    scenario = get_scenario('fig3_aft').replace(duration_s=2.0)
    with _launch(tmp_path, 'scenario:=fig3_aft', f'record:={bag}', 'duration_s:=2.0') as run:
        code = run.wait(START_S + 120)
        text = run.text()
        left = run.left_over()
    assert code == 0, text[-6000:]
    assert _cg_lines(text) == ['run complete (plant exit code 0, EXIT_OK): stopping the other '
                               'nodes'], _cg_lines(text)
    assert not [a for a in FALSE_ALARMS if a in text], text[-6000:]
    _finished_cleanly(text)
    assert left == [], left
    counts = _four_readers(bag)
    assert counts['/plant/applied'] == scenario.n_steps
    t, cols, _ = bag_columns(bag, '/plant/applied')
    np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.plant.dt_ns)
    assert np.max(np.abs(cols['alpha_true'] - simulate(scenario).alpha)) <= 1e-12


@pytest.mark.timeout(600)
def test_the_baselines_death_stops_the_launch_naming_it(tmp_path):
    with _launch(tmp_path, 'mrac:=false', 'duration_s:=600.0') as run:
        run.wait_for('all nodes up', START_S)
        os.kill(launch_pids(run.text())['baseline_node'][0], signal.SIGKILL)
        code = run.wait(120)
        text = run.text()
        left = run.left_over()
    assert _cg_lines(text) == ['baseline ended on its own (killed by SIGKILL): no flight '
                               'without u_bl: the run ends (baseline lost)'], text[-6000:]
    assert code == 0, text[-6000:]  # launch's own exit code: 0 unless the launch itself fails
    _finished_cleanly(text, ('reference_node', 'plant_node'))
    assert left == [], left


@pytest.mark.timeout(600)
def test_ctrl_c_ends_every_node_cleanly_and_closes_the_bag(tmp_path):
    bag = tmp_path / 'bag'
    with _launch(tmp_path, f'record:={bag}', 'duration_s:=600.0') as run:
        run.wait_for('all nodes up', START_S)
        time.sleep(1.0)
        run.ctrl_c()
        code = run.wait(120)
        text = run.text()
        left = run.left_over()
    assert code == 0, text[-6000:]
    assert _cg_lines(text) == [], _cg_lines(text)
    assert 'Traceback' not in text, text[-6000:]
    _finished_cleanly(text)
    assert left == [], left
    run_ = read_bag(bag)
    assert run_.info.closed_cleanly and (bag / 'metadata.yaml').is_file(), run_.info.notices
    assert run_.info.counts['/plant/applied'] > 100


@pytest.mark.timeout(600)
def test_mrac_sigkill_is_respawned_and_the_bag_shows_mrac_ok_0_then_1(tmp_path):
    bag = tmp_path / 'bag'
    scenario = get_scenario('fig3_aft').replace(duration_s=30.0)
    with _launch(tmp_path, 'scenario:=fig3_aft', f'record:={bag}', 'duration_s:=30.0') as run:
        run.wait_for('all nodes up', START_S)
        time.sleep(2.0)  # the gains have adapted
        first = launch_pids(run.text())['mrac_node']
        os.kill(first[0], signal.SIGKILL)
        code = run.wait(400)
        text = run.text()
    assert code == 0, text[-6000:]
    pids = launch_pids(text)['mrac_node']
    assert len(pids) == 2 and pids[0] == first[0], pids  # respawned once
    assert f'process has died [pid {first[0]}, exit code -9' in text, text[-6000:]
    assert 'mrac lost' in text and 'mrac back' in text, text[-6000:]
    assert _cg_lines(text) == ['run complete (plant exit code 0, EXIT_OK): stopping the other '
                               'nodes'], _cg_lines(text)
    t, cols, _ = bag_columns(bag, '/plant/applied')
    assert len(t) == scenario.n_steps
    ok, u_ad = cols['mrac_ok'], cols['u_ad']
    off = np.flatnonzero(ok == 0.0)
    assert off.size > 0 and np.all(np.diff(off) == 1), off  # one stretch on u_bl alone
    assert off[0] > 0 and off[-1] < len(ok) - 1, (off[0], off[-1])  # 1, then 0, then 1
    assert np.all(ok[:off[0]] == 1.0) and np.all(ok[off[-1] + 1:] == 1.0)
    assert np.all(u_ad[off] == 0.0)
    assert np.count_nonzero(u_ad[off[-1] + 1:]) > 100  # u_ad really back


@pytest.mark.timeout(600)
def test_recorder_sigkill_stops_the_launch_and_the_bag_is_reindexed(tmp_path):
    bag = tmp_path / 'bag'
    with _launch(tmp_path, f'record:={bag}', 'duration_s:=600.0') as run:
        run.wait_for('all nodes up', START_S)
        time.sleep(2.5)  # more than flush_period_s: complete chunks on disk
        os.kill(launch_pids(run.text())['recorder'][0], signal.SIGKILL)
        code = run.wait(180)
        text = run.text()
        left = run.left_over()
    lines = _cg_lines(text)
    assert lines[:2] == ['recorder ended on its own (killed by SIGKILL): a bag with a hole '
                         'would look complete: the run stops, the bag is reindexed',
                         f'reindexing {bag}'], lines
    assert len(lines) == 3 and lines[2].startswith(
        f'reindexed (ros2 run cg_recording reindex {bag}): {bag}: recovered '), lines
    assert code == 0, text[-6000:]
    assert left == [], left
    run_ = read_bag(bag)
    assert (bag / 'metadata.yaml').is_file() and run_.info.closed_cleanly, run_.info.notices
    assert run_.info.counts['/plant/applied'] > 100
