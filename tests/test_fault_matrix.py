"""
The fault matrix (docs/faults.md): each documented fault, caused for real, as users meet it.

Real node processes over DDS, started by the ``supervisor`` executable (or by hand, as ``ros2
run`` does, through ``NodeProcesses``); recorded bags are read back with mcap_ros2. Each test
names the item of the fault list it covers; every trajectory the graph flies through a fault
that must not touch it is compared with the in-process simulator, exactly.

1. node deaths: MRAC respawned (plant on u_bl alone meanwhile, then u_ad back), reference
   respawned (the run stays exact), baseline death ends the run with exit 3;
2. a second graph on the domain: refused before step 0 (exit 5), never mixed in;
3. SIGKILL of the supervisor: the nodes go with it, the bag is complete, the next run is exact;
4. a state with a far-future stamp / NaN / another run's id changes nothing;
5. restarting only the plant: the controllers start the new run over.
(6: tests/test_node_signals.py; 7: tests/test_reindex.py and the recorder test below; 8:
tests/test_recorder_disk_full.py.)

Over 400 lines: one test per row of the fault matrix of docs/faults.md.
"""
from __future__ import annotations

import math
import os
import signal
import time

from cg_bringup.graph import build_params, RECORDER
from cg_common.exit_codes import EXIT_BASELINE_LOST, EXIT_OTHER_GRAPH
from cg_common.interfaces import FIELDS
from cg_common.ros_messages import stamp_to_ns
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
from diagnostic_msgs.msg import DiagnosticStatus
from graph_helpers import (alive, bag_columns, NodeProcesses, Probe, PROBE_NAME, Supervised,
                           wait_until)
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
import yaml

pytestmark = [pytest.mark.graph, pytest.mark.slow]

S = 1_000_000_000
DT = 0.01
#: The scenario most faults are flown in: aft c.g., square wave, the MRAC adapting.
ARGS = ('--scenario', 'fig3_aft', '--set', f'plant.dt_s={DT}')


def _scenario(duration_s: float):
    return SCENARIOS['fig3_aft'].replace(duration_s=duration_s, plant={'dt_s': DT})


def _wait_stepping(sup: Supervised, timeout_s: float = 120.0) -> None:
    wait_until(lambda: (sup.log_dir / 'plant.log').is_file()
               and 'all nodes up' in sup.node_log('plant'), timeout_s, 'the graph to start')


def _assert_exact(bag, scenario) -> None:
    """Check that the bag's /plant/applied is the in-process simulation, each step once."""
    t, cols, _ = bag_columns(bag, '/plant/applied')
    assert len(t) > 0
    np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.plant.dt_ns)
    assert np.max(np.abs(cols['alpha_true'] - simulate(scenario).alpha)) == 0.0


# ---- item 1: node deaths, handled per node by the graph's policy --------------------------------
@pytest.mark.timeout(300)
def test_item1_mrac_sigkill_in_real_time_respawns_and_u_ad_comes_back(tmp_path):
    bag = tmp_path / 'bag'
    with Supervised(tmp_path / 'log', *ARGS, '--mode', 'realtime', '--duration-s', '25',
                    '--record', str(bag)) as sup:
        _wait_stepping(sup)
        # Killed after the first transient (the gains have adapted), restarted before the next
        # edge of the square wave at t = 10 s (the gains of a fresh MRAC stay 0 until then).
        time.sleep(2.0)
        first = sup.pids()['mrac']
        os.kill(first, signal.SIGKILL)
        code = sup.wait(180)
        text = sup.text()
    assert code == 0, text
    assert 'mrac died (exit code -9' in text and 'respawning in 1 s (1 of 3)' in text
    assert sup.pids()['mrac'] != first
    t, cols, _ = bag_columns(bag, '/plant/applied')
    # Item 12: the real-time clock starts once u_bl_0 is in, so step 0 applies the baseline's
    # answer to y_0, not a stand-in 0.
    _, bl, _ = bag_columns(bag, '/baseline/output')
    assert cols['u_bl'][0] == bl['u_bl'][0] != 0.0
    ok, u_ad = cols['mrac_ok'], cols['u_ad']
    off = np.flatnonzero(ok == 0.0)
    # One fallback stretch: u_ad exactly 0 in it (the plant does not hold the dead MRAC's last
    # u_ad), mrac_ok 1 before and after, and u_ad really applied again after it.
    assert off.size >= 50, off.size
    assert np.all(np.diff(off) == 1)
    assert np.all(u_ad[off] == 0.0)
    assert np.all(ok[:off[0]] == 1.0) and np.all(ok[off[-1] + 1:] == 1.0)
    assert np.count_nonzero(u_ad[off[-1] + 1:]) > 100
    # The restarted MRAC starts from zero gains: K_r is 0.0 after the longest gap in its stamps
    # (the time it was away). Its very first samples may be missing from the bag: the recorder
    # matches a respawned publisher a little after it starts (docs/faults.md).
    mt, mcols, _ = bag_columns(bag, '/mrac/output')
    back = int(np.argmax(np.diff(mt))) + 1
    assert mt[back] - mt[back - 1] > S // 2 and mt[back] < 10 * S, (mt[back - 1], mt[back])
    assert mcols['K_r'][back - 1] != 0.0
    first_answer = t[off[-1] + 1]  # the plant's first sample with the new MRAC's u_ad
    if mt[back] <= first_answer:  # the recorder has the new MRAC's first answer: gains zero
        assert mcols['K_r'][back] == 0.0, (mt[back], first_answer)
    else:  # missed by the recorder (the fresh gains adapt from the first sample on)
        assert mt[back] - first_answer < 2 * S, (mt[back], first_answer)
        assert mcols['K_r'][back] != mcols['K_r'][back - 1]
    plant = sup.node_log('plant')
    assert 'mrac lost' in plant and 'mrac back' in plant
    # Issue 23, item 6: the new MRAC joins from the sensed state (its reference model does not
    # start at rest while alpha holds 0.05 rad), so no kick: alpha in the 3 s after its first
    # answer, on this plateau, stays within the baseline-only envelope of the plateau (with
    # z_m starting at 0 it reached 0.075 rad in real time, and 0.080 in-process).
    envelope = np.max(np.abs(simulate(_scenario(10.0).replace(mrac_enabled=False)).alpha))
    after = (t >= first_answer) & (t < min(first_answer + 3 * S, 10 * S))
    assert after.any(), (first_answer, t[-1])
    assert np.max(np.abs(cols['alpha_true'][after])) <= envelope, (
        np.max(np.abs(cols['alpha_true'][after])), envelope, first_answer)
    joined = (sup.log_dir / 'mrac.1.log').read_text(encoding='utf-8', errors='replace')
    assert 'joined the run at t = ' in joined, joined


@pytest.mark.timeout(300)
def test_item1_reference_sigkill_respawns_and_the_run_stays_exact(tmp_path):
    scenario = _scenario(30.0)
    bag = tmp_path / 'bag'
    # The loop waits for r while the reference restarts (a new Python process: seconds on a
    # loaded machine): give the baseline's timeout room for it.
    with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '30', '--record', str(bag),
                    '--set', 'plant.mrac_timeout_s=60.0',
                    '--set', 'plant.baseline_timeout_s=30.0') as sup:
        _wait_stepping(sup)
        time.sleep(1.0)
        os.kill(sup.pids()['reference'], signal.SIGKILL)
        code = sup.wait(240)
        text = sup.text()
    assert code == 0, text
    assert 'reference died (exit code -9' in text and 'respawning' in text
    assert 'resends=0' not in sup.node_log('plant')  # the plant re-sent y_k to the new node
    _assert_exact(bag, scenario)


@pytest.mark.timeout(300)
def test_item1_baseline_sigkill_ends_the_run_with_exit_3(tmp_path):
    with Supervised(tmp_path, '--duration-s', '600', '--no-mrac') as sup:
        _wait_stepping(sup)
        pids = sup.pids()
        os.kill(pids['baseline'], signal.SIGKILL)
        code = sup.wait(60)
        text = sup.text()
    assert code == EXIT_BASELINE_LOST, text
    assert 'baseline died (exit code -9' in text and 'baseline lost' in text
    assert not [name for name, pid in pids.items() if alive(pid)]


# ---- item 2: a second graph on the same domain ------------------------------------------------
@pytest.mark.timeout(400)
def test_item2_a_second_graph_is_refused_and_the_first_run_is_untouched(tmp_path):
    scenario = _scenario(600.0)
    bag = tmp_path / 'a_bag'
    with Supervised(tmp_path / 'a', *ARGS, '--duration-s', '600', '--record', str(bag)) as a:
        _wait_stepping(a)
        with Supervised(tmp_path / 'b', *ARGS, '--duration-s', '5') as b:
            b_code = b.wait(60)
            b_text = b.text()
        # A plant started by hand (ros2 run) refuses too.
        params = build_params(scenario=scenario)
        with NodeProcesses(params, tmp_path / 'hand') as hand:
            hand.start('plant')
            hand.procs['plant'].wait(timeout=60)
            plant_code, plant_log = hand.procs['plant'].returncode, hand.log('plant')
        a_running = a.proc.poll() is None
        os.kill(a.proc.pid, signal.SIGINT)  # enough: A's record is checked up to here
        a_code = a.wait(120)
        a_text = a.text()
    domain = os.environ['ROS_DOMAIN_ID']
    assert b_code == EXIT_OTHER_GRAPH, b_text
    line = [ln for ln in b_text.splitlines() if 'another cg-mrac graph' in ln]
    assert len(line) == 1 and f'ROS_DOMAIN_ID={domain}' in line[0], b_text
    assert 'started' not in b_text  # refused before anything started
    assert plant_code == EXIT_OTHER_GRAPH, plant_log
    assert f'another cg-mrac graph is on ROS_DOMAIN_ID={domain}' in plant_log
    assert a_running and a_code == 128 + signal.SIGINT, a_text
    t, _, _ = bag_columns(bag, '/plant/applied')
    _assert_exact(bag, scenario.replace(duration_s=len(t) * DT))
    bt, _, frames = bag_columns(bag, '/baseline/output')
    assert len(bt) in (len(t), len(t) + 1) and len(set(frames)) == 1  # nothing foreign


@pytest.mark.timeout(400)
def test_item2_graphs_started_at_once_never_mix(tmp_path):
    """Same domain: each run completes exactly or is refused; --domain auto: both complete."""
    scenario = _scenario(10.0)
    runs = [Supervised(tmp_path / f'r{i}', *ARGS, '--duration-s', '10',
                       '--record', str(tmp_path / f'bag{i}')) for i in range(2)]
    try:
        codes = [r.wait(300) for r in runs]
    finally:
        for r in runs:
            r.close()
    # Both may refuse (each plant sees the other before step 0): safe, never mixed.
    assert set(codes) <= {0, EXIT_OTHER_GRAPH}, [r.text() for r in runs]
    for i, code in enumerate(codes):
        if code == 0:
            _assert_exact(tmp_path / f'bag{i}', scenario)
    auto = [Supervised(tmp_path / f'auto{i}', *ARGS, '--duration-s', '10', '--domain', 'auto',
                       '--record', str(tmp_path / f'auto_bag{i}')) for i in range(2)]
    try:
        codes = [r.wait(300) for r in auto]
        domains = [r.text().split('ROS_DOMAIN_ID=')[1].split(':')[0] for r in auto]
    finally:
        for r in auto:
            r.close()
    assert codes == [0, 0], [r.text() for r in auto]
    assert domains[0] != domains[1]
    for i in range(2):
        _assert_exact(tmp_path / f'auto_bag{i}', scenario)


# ---- item 3: SIGKILL of the supervisor ---------------------------------------------------------
@pytest.mark.timeout(400)
def test_item3_sigkill_of_the_supervisor_takes_every_node_with_it(tmp_path):
    bag = tmp_path / 'bag'
    with Supervised(tmp_path / 'a', *ARGS, '--duration-s', '600', '--record', str(bag)) as sup:
        _wait_stepping(sup)
        time.sleep(3.0)  # steps get recorded
        pids = sup.pids()
        assert set(pids) == {RECORDER.name, 'reference', 'baseline', 'mrac', 'plant'}
        os.kill(sup.proc.pid, signal.SIGKILL)
        sup.proc.wait()
        wait_until(lambda: not any(alive(p) for p in pids.values()), 30,
                   'every node to end with the supervisor')
    # The recorder got SIGTERM: it closed the bag itself (metadata.yaml, summary).
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    t, _, _ = bag_columns(bag, '/plant/applied')
    assert counts['/plant/applied'] == len(t) > 0
    # Nothing is left to disturb the next run: it is exact.
    scenario = _scenario(10.0)
    with Supervised(tmp_path / 'b', *ARGS, '--duration-s', '10',
                    '--record', str(tmp_path / 'bag2')) as nxt:
        code = nxt.wait(300)
        text = nxt.text()
    assert code == 0, text
    _assert_exact(tmp_path / 'bag2', scenario)


# ---- item 4 (and 2): samples that must not enter the loop --------------------------------------
def _intruder(node, sent: dict) -> None:
    """
    Publish into a running graph what a user, a neighbour or a second graph might.

    With ROS's default QoS (``ros2 topic pub``): never matched with the loop. With the graph's
    own QoS (a second graph, or a node written with ``cg_common.ros_node``): matched, and the
    run id and stamp checks must keep it out.
    """
    from cg_common.ros_node import publisher_qos

    plain = QoSProfile(depth=10)  # ros2 topic pub's default: reliable, volatile
    pubs: dict = {}

    def on_state(msg: JointState) -> None:
        k = stamp_to_ns(msg.header.stamp) // int(DT * S)
        run_id = msg.header.frame_id
        if k == 50 and not pubs:  # mid-run (before step 0 the plant would refuse to start)
            for t in ('/plant/state', '/baseline/output', '/mrac/output'):
                pubs[t] = node.create_publisher(JointState, t, publisher_qos(t))
                pubs['plain' + t] = node.create_publisher(JointState, t, plain)
        if k in (100, 101):
            # ros2 topic pub --once /plant/state ... "{header: {stamp: {sec: 100000}},
            #   name: [alpha, q], position: [.nan, 0.0]}": no run id, future stamp, NaN.
            bad = JointState(name=list(FIELDS['/plant/state']), position=[math.nan, 0.0])
            bad.header.stamp.sec = 100000
            for which in ('', 'plain'):
                pubs[which + '/plant/state'].publish(bad)
            # The same with this run's id: the stamp check alone must keep it out.
            bad.header.frame_id = run_id
            pubs['/plant/state'].publish(bad)
            bad.position = [0.3, 0.0]
            pubs['/plant/state'].publish(bad)
            pubs['plain/plant/state'].publish(bad)
            sent['states'] = sent.get('states', 0) + 3
        if k in range(200, 210):
            # A second graph's controllers: right stamp, another run id.
            for topic in ('/baseline/output', '/mrac/output'):
                out = JointState(header=msg.header, name=list(FIELDS[topic]),
                                 position=[0.5] * len(FIELDS[topic]))
                out.header.frame_id = 'run-00000000'
                pubs[topic].publish(out)
                pubs['plain' + topic].publish(out)
            sent['outputs'] = sent.get('outputs', 0) + 1
    # Deep: creating the publishers at k = 50 takes long enough for 100 states to come.
    node.create_subscription(JointState, '/plant/state', on_state, QoSProfile(depth=100000))


@pytest.mark.timeout(300)
def test_item4_future_stamps_nan_and_foreign_samples_change_nothing(tmp_path):
    scenario = _scenario(20.0)
    bag = tmp_path / 'bag'
    sent: dict = {}
    probe = Probe(('/plant/applied',), name='intruder', setup=lambda n: _intruder(n, sent))
    try:
        with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '20', '--record', str(bag),
                        '--set', 'plant.wait_for=intruder') as sup:
            code = sup.wait(240)
            text = sup.text()
        statuses = {name: [s for _, s in probe.statuses if s.name == name]
                    for name in ('plant', 'baseline', 'mrac')}
    finally:
        probe.close()
    assert code == 0, text
    assert sent == {'states': 6, 'outputs': 10}
    _assert_exact(bag, scenario)

    def last(name: str) -> dict:
        return {v.key: v.value for v in statuses[name][-1].values}
    for name in ('baseline', 'mrac'):
        values = last(name)
        # No run id: foreign; this run's id but 100000 s ahead: out of the window; counted
        # once each (stale_samples does not count them again), NaN never 'rejected' as a value.
        assert values['foreign_state'] == '2', values
        assert values['ahead_samples'] == '4', values
        assert values['stale_samples'] == '0' and values['rejected_state'] == '0', values
        assert values['gaps'] == '0' and values['missing_samples'] == '0', values
        levels = [s.level for s in statuses[name]]
        assert DiagnosticStatus.WARN in levels, (name, levels)  # dropping samples shows
        assert values['unmatched_publishers'] == '1', values  # the plain /plant/state one
    plant = last('plant')
    assert plant['foreign_u_bl'] == '10' and plant['foreign_u_ad'] == '10', plant
    assert plant['rejected_u_bl'] == '0', plant
    assert plant['unmatched_publishers'] == '2', plant  # the plain outputs: never matched
    assert any(s.level == DiagnosticStatus.WARN and 'foreign' in s.message
               for s in statuses['plant']), [s.message for s in statuses['plant']]
    named = [s.message for s in statuses['plant'] if 'not of this graph' in s.message]
    assert named and all(f'/intruder on {t}' in named[-1] for t in
                         ('/plant/state', '/baseline/output', '/mrac/output')), named


@pytest.mark.timeout(300)
def test_item4_a_malformed_state_of_the_run_is_rejected_and_the_last_good_one_stands_in(
        tmp_path):
    """
    Play the plant: the baseline counts the NaN state and answers with the last good y.

    And (item 13) a state that never came (k = 8 skipped) is reported as a gap.
    """
    from cg_plant.reference import reference_value

    scenario = _scenario(1.0)
    got: dict[int, float] = {}
    states = {k: (0.001 * k, 0.0002 * k) for k in range(12) if k != 8}
    order = sorted(states)

    def setup(node):
        from cg_common.ros_node import publisher_qos
        pub = node.create_publisher(JointState, '/plant/state', publisher_qos('/plant/state'))

        def send(k: int) -> None:
            msg = JointState(name=list(FIELDS['/plant/state']), position=list(states[k]))
            msg.header.frame_id = 'run-fake0001'
            msg.header.stamp.nanosec = k * int(DT * S)
            if k == 5:
                msg.position = [math.nan, 0.0]
            pub.publish(msg)

        def on_bl(msg: JointState) -> None:
            k = stamp_to_ns(msg.header.stamp) // int(DT * S)
            got[k] = msg.position[0]
            if k != order[-1]:
                send(order[order.index(k) + 1])
        node.create_subscription(JointState, '/baseline/output', on_bl, 100)
        node.create_timer(0.5, lambda: send(0) if not got else None)

    params = build_params(scenario=scenario)
    probe = Probe((), name='plant', setup=setup)
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start('reference')
            graph.start('baseline')
            wait_until(lambda: len(got) == len(states), 120, 'the baseline to answer 11 states')
            wait_until(lambda: any(s.name == 'baseline' and s.values
                                   and {v.key: v.value for v in s.values}['steps'] == '11'
                                   for _, s in probe.statuses), 30, 'its status')
        status = [s for _, s in probe.statuses if s.name == 'baseline'][-1]
    finally:
        probe.close()
    values = {v.key: v.value for v in status.values}
    assert values['rejected_state'] == '1', values
    assert values['gaps'] == '1' and values['missing_samples'] == '1', values
    assert any(s.name == 'baseline' and s.level == DiagnosticStatus.WARN and 'missing' in s.message
               for _, s in probe.statuses)
    controller = scenario.baseline.make_controller()
    for k in order:
        y = np.array(states[4 if k == 5 else k])
        r = reference_value(scenario.reference, k * int(DT * S))
        assert got[k] == controller.step(y, r, DT).u_bl, k


# ---- item 5: restarting only the plant ---------------------------------------------------------
@pytest.mark.timeout(400)
def test_item5_restarting_only_the_plant_starts_the_controllers_over(tmp_path):
    scenario = _scenario(8.0)
    params = build_params(scenario=scenario, sets=[f'plant.wait_for={PROBE_NAME}'])
    sim = simulate(scenario).alpha
    probe = Probe(('/plant/applied',))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all(skip=('plant',))
            for run in range(2):
                graph.start('plant')
                graph.procs['plant'].wait(timeout=240)
                assert graph.procs['plant'].returncode == 0, graph.log('plant')
                alpha = _by_run(probe)[run]
                assert len(alpha) == scenario.n_steps, (run, len(alpha))
                assert np.max(np.abs(alpha - sim)) == 0.0, run
            logs = {n: graph.log(n) for n in ('baseline', 'mrac', 'reference')}
    finally:
        probe.close()
    for name in ('baseline', 'mrac'):
        assert 'new plant run' in logs[name], logs[name]


def _by_run(probe: Probe) -> list[np.ndarray]:
    """alpha_true of /plant/applied split by run, in arrival order (stamps restart at 0)."""
    samples = probe._decode('/plant/applied')
    idx = FIELDS['/plant/applied'].index('alpha_true')
    runs: list[list[float]] = []
    for t_ns, values in samples:
        if t_ns == 0:
            runs.append([])
        runs[-1].append(values[idx])
    return [np.array(r) for r in runs]


# ---- item 9: outside publishers and tools ------------------------------------------------------
@pytest.mark.timeout(300)
def test_item9_a_users_node_with_default_qos_drives_the_loop_without_the_reference_node(
        tmp_path):
    """--no-reference: r is whatever a user's node last published (default QoS), held."""
    bag = tmp_path / 'bag'
    commands = [0.02, 0.05]

    def setup(node):
        pub = node.create_publisher(JointState, '/reference', 10)  # default QoS, as a user's
        start = time.monotonic()

        def tick() -> None:
            r = commands[0] if time.monotonic() - start < 4.0 else commands[1]
            pub.publish(JointState(name=['r'], position=[r]))  # no stamp, no run id
        node.create_timer(0.05, tick)

    probe = Probe((), name='stick', setup=setup)
    try:
        with Supervised(tmp_path / 'log', *ARGS, '--mode', 'realtime', '--duration-s', '10',
                        '--no-reference', '--record', str(bag)) as sup:
            code = sup.wait(180)
            text = sup.text()
    finally:
        probe.close()
    assert code == 0, text
    assert 'started reference' not in text
    _, cols, _ = bag_columns(bag, '/baseline/output')
    t, applied, _ = bag_columns(bag, '/plant/applied')
    alpha = applied['alpha_true']
    # The loop followed the user's commands: alpha settles near each of them in turn.
    assert set(np.unique(np.round(cols['y_ref'][-10:], 3))) <= {0.05}
    assert abs(alpha[-1] - commands[1]) < 0.01, alpha[-1]
    assert np.min(np.abs(alpha - commands[0])) < 0.002


@pytest.mark.timeout(300)
def test_item9_a_late_subscriber_gets_the_next_sample_not_an_old_one(tmp_path):
    """ros2 topic echo --once /mrac/output (it requests what the publisher offers): fresh."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    probe = Probe(('/plant/state',))
    late = None
    try:
        with Supervised(tmp_path / 'log', *ARGS, '--mode', 'realtime', '--duration-s', '20',
                        '--set', f'plant.wait_for={PROBE_NAME}') as sup:
            wait_until(lambda: probe.last_stamp('/plant/state') >= 5 * S, 120, 't = 5 s')
            offered = [i.qos_profile for i in
                       probe.node.get_publishers_info_by_topic('/mrac/output')]
            now = probe.last_stamp('/plant/state')
            late = Probe(('/mrac/output',), name='late')
            wait_until(lambda: late.last_stamp('/mrac/output') >= 0, 30, 'a late sample')
            first = late._decode('/mrac/output')[0][0]
            sup.wait(120)
    finally:
        probe.close()
        if late is not None:
            late.close()
    assert [(q.reliability, q.durability) for q in offered] == [
        (ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE)]
    assert first >= now, (first, now)  # the next sample, not a replay of the history


@pytest.mark.timeout(300)
def test_item9_a_recorder_started_by_hand_loses_nothing(tmp_path):
    """ros2 run cg_recording recorder -p output_dir:=..., then the graph: the plant waits."""
    from cg_testing.recording import start_recorder, stop

    scenario = _scenario(5.0)
    bag = tmp_path / 'bag'
    rec = start_recorder(bag)
    try:
        time.sleep(2.0)  # started by hand, a little before the graph
        assert rec.poll() is None
        with NodeProcesses(build_params(scenario=scenario), tmp_path / 'graph') as graph:
            graph.start_all()
            graph.procs['plant'].wait(timeout=240)
            plant_log = graph.log('plant')
        log = stop(rec, signal.SIGINT)
        (tmp_path / 'recorder.log').write_text(log)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert graph.procs['plant'].returncode == 0, plant_log
    assert 'recorder on the graph: waiting for it' in plant_log, plant_log
    _assert_exact(bag, scenario)
    for topic in ('/plant/state', '/baseline/output', '/mrac/output', '/reference'):
        t, _, _ = bag_columns(bag, topic)
        assert t[0] == 0 and len(np.unique(t)) >= scenario.n_steps, (topic, t[:3], log)


# ---- item 7 under the supervisor: a recorder killed mid-run ------------------------------------
@pytest.mark.timeout(300)
def test_item7_recorder_sigkill_under_the_supervisor_is_reindexed(tmp_path):
    """The run stops (exit 1); the supervisor reindexes the bag; every reader reads it."""
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    bag = tmp_path / 'bag'
    with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '600', '--record', str(bag)) as sup:
        _wait_stepping(sup)
        time.sleep(4.0)  # a few flushes (flush_period_s 1 s)
        os.kill(sup.pids()[RECORDER.name], signal.SIGKILL)
        code = sup.wait(120)
        text = sup.text()
    assert code == 1, text
    assert 'recorder died (exit code -9' in text and 'reindexed: ' in text, text
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    total = meta['message_count']
    with Reader(bag) as reader:
        assert sum(1 for _ in reader.messages()) == total > 0
    with AnyReader([bag]) as reader:
        assert sum(1 for _ in reader.messages()) == total
    with open(next(bag.glob('*.mcap')), 'rb') as handle:
        assert sum(1 for _ in make_reader(handle).iter_messages()) == total
    t, _, _ = bag_columns(bag, '/plant/applied')  # mcap_ros2
    np.testing.assert_array_equal(t, np.arange(len(t)) * int(DT * S))
    assert len(t) > 100


# ---- item 8 under the supervisor: the disk fills during a run ---------------------------------
@pytest.mark.timeout(300)
def test_item8_disk_full_under_the_supervisor_stops_the_run_with_exit_6(tmp_path):
    from cg_testing.tmpfs import tmpfs

    with tmpfs(tmp_path / 'disk', '300k', unavailable=pytest.skip) as disk:
        bag = disk / 'bag'
        with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '600',
                        '--record', str(bag)) as sup:
            code = sup.wait(240)
            text = sup.text()
            recorder = sup.node_log(RECORDER.name)
        t, _, _ = bag_columns(bag, '/plant/applied')
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert code == 6, text
    lines = [ln for ln in recorder.splitlines() if 'no space left on' in ln]
    assert len(lines) == 1 and 'Traceback' not in recorder, recorder
    assert 'recorder died (exit code 6' in text and 'no space left' in text, text
    assert len(t) > 0 and meta['rosbag2_bagfile_information']['message_count'] > len(t)


# ---- item 10: the rows of docs/faults.md, each caused as stated (issue 21 item 7) --------------
@pytest.mark.timeout(300)
def test_item1_mrac_alive_but_silent_falls_back_and_comes_back_without_a_respawn(tmp_path):
    """SIGSTOP the MRAC for 3 s (alive, silent), then SIGCONT: fallback, no respawn, u_ad back."""
    with Supervised(tmp_path / 'log', *ARGS, '--mode', 'realtime', '--duration-s', '15') as sup:
        _wait_stepping(sup)
        time.sleep(2.0)
        mrac = sup.pids()['mrac']
        os.kill(mrac, signal.SIGSTOP)
        time.sleep(3.0)
        os.kill(mrac, signal.SIGCONT)
        code = sup.wait(180)
        text, plant = sup.text(), sup.node_log('plant')
    assert code == 0, text
    assert 'respawning' not in text and sup.pids()['mrac'] == mrac, text
    lost, back = plant.find('mrac lost'), plant.find('mrac back')
    assert 0 < lost < back, plant
    summary = {k: v for k, _, v in (item.strip().partition('=') for item in
               plant.split('summary:')[-1].split(','))}
    assert summary['mrac_losses'] == '1' and int(summary['fallback_steps']) >= 100, summary


@pytest.mark.timeout(300)
def test_item1_plant_death_ends_the_run_with_the_plants_exit_code(tmp_path):
    """SIGKILL the plant: the run ends at once with exit code 1 (a signal), nodes stopped."""
    with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '600') as sup:
        _wait_stepping(sup)
        pids = sup.pids()
        os.kill(pids['plant'], signal.SIGKILL)
        code = sup.wait(60)
        text = sup.text()
    assert code == 1, text
    assert 'plant ended with exit code -9' in text, text
    assert not [name for name, pid in pids.items() if alive(pid)]


def _kill_respawned(sup: Supervised, name: str, times: int) -> None:
    """SIGKILL node ``name`` ``times`` times, each time once its respawn is up and stepping."""
    for i in range(times):
        wait_until(lambda i=i: len([p for n, p in re_started(sup) if n == name]) == i + 1, 120,
                   f'{name} start #{i + 1}')
        pid = [p for n, p in re_started(sup) if n == name][-1]
        time.sleep(2.0)  # it is up (imports, matching) and in the loop
        os.kill(pid, signal.SIGKILL)


def re_started(sup: Supervised) -> list[tuple[str, int]]:
    """Every (node, pid) the supervisor said it started, in order (respawns too)."""
    import re
    return [(m.group(1), int(m.group(2)))
            for m in re.finditer(r'started (\w+) \(pid (\d+)\)', sup.text())]


@pytest.mark.timeout(600)
def test_item1_the_reference_is_respawned_3_times_then_the_run_ends_with_exit_1(tmp_path):
    with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '600',
                    '--set', 'plant.baseline_timeout_s=60.0',
                    '--set', 'plant.mrac_timeout_s=60.0') as sup:
        _wait_stepping(sup)
        _kill_respawned(sup, 'reference', 4)
        code = sup.wait(120)
        text = sup.text()
    assert code == 1, text
    for n in (1, 2, 3):
        assert f'respawning in 0.5 s ({n} of 3)' in text, text
    assert 'reference died (exit code -9' in text and \
        'was respawned 3 times already: stopping the run' in text, text


@pytest.mark.timeout(600)
def test_item1_the_mrac_is_respawned_3_times_then_the_run_goes_on_without_it(tmp_path):
    probe = Probe(('/plant/applied',))
    try:
        with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '600',
                        '--set', f'plant.wait_for={PROBE_NAME}') as sup:
            _wait_stepping(sup)
            _kill_respawned(sup, 'mrac', 4)
            wait_until(lambda: 'the run goes on without it' in sup.text(), 60, 'the verdict')
            # The run goes on: on u_bl alone from mrac_timeout_s after the last death.
            time.sleep(3.0)
            k0 = probe.last_stamp('/plant/applied')
            time.sleep(3.0)
            k1 = probe.last_stamp('/plant/applied')
            running = sup.proc.poll() is None
            os.kill(sup.proc.pid, signal.SIGINT)
            code = sup.wait(120)
            text = sup.text()
            plant_log = sup.node_log('plant')  # with its stacks if it hung (STACKS_SIGNAL)
        _, ok = probe.column('/plant/applied', 'mrac_ok')
    finally:
        probe.close()
    assert running and k1 > k0, (k0, k1, text[-2000:], plant_log[-6000:])
    assert code == 128 + signal.SIGINT, text
    assert 'mrac died (exit code -9' in text and 'respawning in 1 s (3 of 3)' in text, text
    assert 'was respawned 3 times already: the run goes on without it' in text, text
    assert np.all(ok[-100:] == 0.0)  # on u_bl alone at the end


@pytest.mark.timeout(400)
def test_item2_a_second_graph_appearing_mid_run_is_reported_after_the_ghost_wait_and_ignored(
        tmp_path):
    """
    Check that a second graph appearing mid-run is reported after the ghost wait and ignored.

    Graph B's controllers and reference appear during A's run, with a plant of B's run id (one
    that skipped the check): A's plant reports it once GHOST_GRACE_S (6 s) have passed, not
    before; A's trajectory stays exactly ``simulate()``; A's nodes count B's samples foreign.
    """
    from cg_plant.plant_node import GHOST_GRACE_S
    from cg_common.ros_node import publisher_qos

    scenario = _scenario(600.0)
    bag = tmp_path / 'bag'
    b_run = 'run-bbbb0002'
    b_plant_on = {'on': False}

    def b_plant(node) -> None:  # graph B's plant: /plant/state with B's run id, graph QoS
        pubs: list = []  # created when B appears (before A's step 0, A would refuse to start)
        k = {'k': 0}

        def tick() -> None:
            if not b_plant_on['on']:
                return
            if not pubs:
                pubs.append(node.create_publisher(JointState, '/plant/state',
                                                  publisher_qos('/plant/state')))
            pub = pubs[0]
            msg = JointState(name=list(FIELDS['/plant/state']), position=[0.0, 0.0])
            msg.header.frame_id = b_run
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k['k'] * int(DT * S), S)
            pub.publish(msg)
            k['k'] += 1
        node.create_timer(0.1, tick)

    probe = Probe((), name='watcher', setup=b_plant)
    try:
        with Supervised(tmp_path / 'a', *ARGS, '--duration-s', '600', '--record', str(bag)) as a:
            _wait_stepping(a)
            with NodeProcesses(build_params(scenario=scenario, run_id=b_run),
                               tmp_path / 'b') as b:
                for name in ('reference', 'baseline', 'mrac'):
                    b.start(name)
                b_started = time.monotonic()
                b_plant_on['on'] = True
                wait_until(lambda: probe.find_status('plant', 'another cg-mrac graph') is not None,
                           90, "A's plant to report graph B")
                warned = next(w for w, s in probe.statuses
                              if s.name == 'plant' and 'another cg-mrac graph' in s.message)
                time.sleep(2.0)
            os.kill(a.proc.pid, signal.SIGINT)
            a_code = a.wait(120)
            a_text, a_plant = a.text(), a.node_log('plant')
        statuses = {n: [s for _, s in probe.statuses if s.name == n] for n in ('baseline', 'mrac')}
    finally:
        probe.close()
    assert a_code == 128 + signal.SIGINT, a_text
    assert warned - b_started >= GHOST_GRACE_S, warned - b_started
    domain = os.environ['ROS_DOMAIN_ID']
    assert (f'another cg-mrac graph on ROS_DOMAIN_ID={domain}' in a_plant
            and 'its samples are ignored' in a_plant), a_plant
    t, _, _ = bag_columns(bag, '/plant/applied')
    _assert_exact(bag, scenario.replace(duration_s=len(t) * DT))
    _, _, frames = bag_columns(bag, '/baseline/output')
    assert b_run in frames  # B's samples were on the wire (the bag keeps them) ...
    for name, sts in statuses.items():  # ... and A's controllers counted them, never used
        values = {v.key: v.value for v in sts[-1].values}
        assert int(values['foreign_state']) > 10, (name, values)


@pytest.mark.timeout(400)
def test_item4_a_state_stamped_behind_in_a_real_graph_is_stale_and_changes_nothing(tmp_path):
    """A state of this run stamped 0.5 s behind (graph QoS): stale, counted, the run exact."""
    from cg_common.ros_node import publisher_qos

    # 20 s: after the second stale state (t = 6 s) the run lasts long enough for the nodes'
    # 1 s periodic status to report it (a 10 s lock-step run could end before that status)
    scenario = _scenario(20.0)
    bag = tmp_path / 'bag'
    sent = {'n': 0}

    def setup(node) -> None:
        pubs: list = []  # created mid-run (before step 0 the plant would refuse to start)

        def on_state(msg: JointState) -> None:
            k = stamp_to_ns(msg.header.stamp) // int(DT * S)
            if k == 50:
                pubs.append(node.create_publisher(JointState, '/plant/state',
                                                  publisher_qos('/plant/state')))
            if k in (300, 600):
                pub = pubs[0]
                old = JointState(header=msg.header, name=list(FIELDS['/plant/state']),
                                 position=[0.2, 0.0])
                old.header.stamp.sec, old.header.stamp.nanosec = divmod((k - 50) * int(DT * S),
                                                                        S)
                pub.publish(old)
                sent['n'] += 1
        node.create_subscription(JointState, '/plant/state', on_state, QoSProfile(depth=100000))

    probe = Probe((), name='intruder', setup=setup)
    try:
        with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '20', '--record', str(bag),
                        '--set', 'plant.wait_for=intruder') as sup:
            code = sup.wait(240)
            text = sup.text()
        last = {n: [s for _, s in probe.statuses if s.name == n][-1]
                for n in ('baseline', 'mrac')}
    finally:
        probe.close()
    assert code == 0, text
    assert sent['n'] == 2
    _assert_exact(bag, scenario)
    for name, status in last.items():
        values = {v.key: v.value for v in status.values}
        assert values['stale_samples'] == '2' and values['rejected_state'] == '0', (name, values)


@pytest.mark.timeout(400)
def test_item4_a_far_ahead_state_confirmed_by_the_next_is_taken_after_a_controller_stall(
        tmp_path):
    """
    Check that a far-ahead state is taken once the next one confirms it.

    Real time: the baseline stopped 11 s (longer than its 1000-sample window at 100 Hz); the
    first state it then takes is far ahead, refused, and taken once the next one confirms it.
    """
    with Supervised(tmp_path / 'log', *ARGS, '--mode', 'realtime', '--duration-s', '25',
                    '--set', 'plant.baseline_timeout_s=60.0') as sup:
        _wait_stepping(sup)
        probe = Probe((), name='watcher')
        try:
            time.sleep(2.0)
            baseline = sup.pids()['baseline']
            os.kill(baseline, signal.SIGSTOP)
            time.sleep(11.0)
            os.kill(baseline, signal.SIGCONT)
            code = sup.wait(180)
            text = sup.text()
            statuses = [s for _, s in probe.statuses if s.name == 'baseline']
        finally:
            probe.close()
    assert code == 0, text
    values = {v.key: v.value for v in statuses[-1].values}
    assert int(values['ahead_samples']) >= 1, values
    assert int(values['gaps']) >= 1 and int(values['missing_samples']) >= 1000, values
    assert int(values['steps']) > 500, values  # and it answered again after the jump
