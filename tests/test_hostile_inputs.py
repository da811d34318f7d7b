"""
Hostile and odd inputs (docs/faults.md, "hostile and odd inputs"; issue 21), caused for real.

Real node processes over DDS: the graph runs under the ``supervisor`` as users run it
(``--mode realtime --set plant.dt_s=0.01``), and a neighbour on the same ROS domain
(``cg_testing.hostile``, its own process) does what a careless or hostile one does. Where the
target is relative (missed steps), a clean run of the same graph flies at the same time on a
domain of its own (``--domain auto``), so both meet the same load of this shared machine.

1. one 20 MB message on each input topic: no cost to the run (missed steps, MRAC, RSS);
2. a flood on /reference at the highest rate one Python process reaches: contained;
3. a controller that sends only NaN is a lost controller; a law whose state turns non-finite is
   reset and no NaN leaves the MRAC; a subnormal parameter is refused alike by the supervisor,
   the node and a live set;
4. a plant stopped (SIGSTOP) for 5 s and 3 s blames no controller;
5. a stray message and a 20 MB one in a recorded bag: analyse and replay read the rest.

Over 400 lines: one row per hostile input of docs/faults.md.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

from cg_bringup.graph import build_params, find_executable
from cg_common.exit_codes import EXIT_BAD_PARAMETERS, EXIT_BASELINE_LOST
from cg_common.interfaces import FIELDS
from cg_common.ros_messages import stamp_to_ns
from cg_common.ros_node import publisher_qos
from cg_sim.scenario import SCENARIOS
from diagnostic_msgs.msg import DiagnosticStatus
from graph_helpers import (bag_columns, Neighbour, NodeProcesses, plant_summary, Probe,
                           rss_mib, status_values, Supervised, wait_until)
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

pytestmark = [pytest.mark.graph, pytest.mark.slow]

S = 1_000_000_000
DT = 0.01
REALTIME = ('--scenario', 'fig3_aft', '--mode', 'realtime', '--set', f'plant.dt_s={DT}')
NODES = ('reference', 'baseline', 'mrac', 'plant')


def _stepping_since(sup: Supervised, timeout_s: float = 180.0) -> float:
    """Wait until the plant's step 0; return the wall time it was seen."""
    wait_until(lambda: (sup.log_dir / 'plant.log').is_file()
               and 'all nodes up' in sup.node_log('plant'), timeout_s, 'the graph to start')
    return time.monotonic()


def _missed_allowance(clean_missed: float, steps: float) -> float:
    """
    Most missed steps a run with the 24 MB messages may have, against the clean run beside it.

    2 % of the steps: what DDS itself spends delivering the two matched 24 MB messages to each
    reader before any node can refuse them (bench/hostile_inputs.py, docs/faults.md: up to +1.3 %
    per matched message over three rounds); plus 3 sigma of the difference of two runs'
    missed-step counts (Poisson: sqrt(2 n)), which on a loaded machine is the larger term (CI:
    clean 136 missed of 2029, the run beside it 175). The code before issue 21 missed 18 % of its
    steps here.
    """
    return clean_missed + 0.02 * steps + 3.0 * math.sqrt(2.0 * clean_missed)


#: Most missed steps the plain flood may add to the clean run beside it, as a share of the steps.
#: The two runs share the machine with the flooding process, so what is left is their noise,
#: which comes in bursts: 14 side-by-side pairs (2026-12-20, this test with a print) differed
#: by -95 to +139 missed steps of 2048-2216 (at most 6.6 %), with clean runs missing 51-619.
#: A flood the loop matches (graph QoS) costs 416-983 of about 2000 steps (docs/faults.md).
FLOOD_MISSED_SHARE = 0.08


def _side_by_side(tmp_path, during, *, record: bool = False, duration_s: float = 20.0):
    """
    Fly the clean run (``--domain auto``) and the tested one (this domain) at the same time.

    ``during(sup, t0)`` acts on the tested run once it steps (t0: the wall time of its step 0).
    Returns (clean, tested) as (exit code, plant summary, supervisor text, Supervised); with
    ``record`` the bags are ``tmp_path / 'clean_bag'`` and ``tmp_path / 'bag'``.
    """
    args = (*REALTIME, '--duration-s', str(duration_s))
    clean = Supervised(tmp_path / 'clean', *args, '--domain', 'auto',
                       *(['--record', str(tmp_path / 'clean_bag')] if record else []))
    tested = Supervised(tmp_path / 'tested', *args,
                        *(['--record', str(tmp_path / 'bag')] if record else []))
    try:
        during(tested, _stepping_since(tested))
        out = []
        for sup in (clean, tested):
            code = sup.wait(240)
            out.append((code, plant_summary(sup.node_log('plant')), sup.text(), sup))
        return out
    finally:
        clean.close()
        tested.close()


# ---- item 1: an oversized message on an input topic -----------------------------------------
def test_item1_one_20mb_message_on_each_input_topic_costs_the_run_nothing(tmp_path):
    """
    Check that a 20 MB message on each input topic costs the run nothing.

    10^6 names and positions (24 MB) on /plant/state and /reference, from a plain publisher
    (ROS's default QoS) and from one with the graph's own QoS, which the nodes match and must
    refuse from the CDR header: missed steps within ``_missed_allowance`` of the clean run (2 % of
    the steps and the two runs' noise), no MRAC loss, every
    node's RSS within 5 MiB of what it was before the first message.
    """
    cases = [('/plant/state', False), ('/reference', False), ('/plant/state', True),
             ('/reference', True)]
    neighbours = [Neighbour('oversized', '--topic', topic, *(['--graph-qos'] if qos else []),
                            '--node-name', f'neighbour{i}')
                  for i, (topic, qos) in enumerate(cases)]
    rss: dict[str, tuple[float, float]] = {}

    def during(sup: Supervised, t0: float) -> None:
        pids = sup.pids()
        wait_until(lambda: time.monotonic() > t0 + 3.0, 10, 't = 3 s')
        before = {n: rss_mib(pids[n]) for n in NODES}
        for i, neighbour in enumerate(neighbours):  # t = 4, 6, 8, 10 s
            wait_until(lambda i=i: time.monotonic() > t0 + 4.0 + 2.0 * i, 30, 'the next message')
            neighbour.fire()
        wait_until(lambda: time.monotonic() > t0 + 15.0, 30, 't = 15 s')
        rss.update({n: (before[n], rss_mib(pids[n])) for n in NODES})

    watcher = Probe((), name='watcher')
    try:
        (clean_code, clean, clean_text, _), (code, tested, text, sup) = \
            _side_by_side(tmp_path, during)
        last = {n: [s for _, s in watcher.statuses if s.name == n][-1]
                for n in ('baseline', 'mrac', 'reference')}
    finally:
        watcher.close()
        reports = [n.close() for n in neighbours]
    assert clean_code == 0, clean_text
    assert code == 0, text
    assert [r.get('sent') for r in reports] == [1, 1, 1, 1], reports
    assert all(r['bytes'] > 20_000_000 for r in reports), reports
    # Matched (graph QoS): sent to the nodes; the plain publishers were not matched at all.
    assert [r['matched'] > 0 for r in reports] == [False, False, True, True], reports
    missed, clean_missed = float(tested['missed_steps']), float(clean['missed_steps'])
    steps = float(tested['deadlines'])
    assert missed <= _missed_allowance(clean_missed, steps), (missed, clean_missed, steps)
    assert tested['mrac_losses'] == '0' and tested['fallback_steps'] == '0', tested
    growth = {n: after - before for n, (before, after) in rss.items()}
    assert all(before > 0 and after > 0 for before, after in rss.values()), rss
    assert max(growth.values()) <= 5.0, growth
    # The nodes saw them: the plain publishers not matched (one per topic a node takes), the
    # matched /reference message refused as another run's (no run id). The /plant/state one
    # may have been replaced unread by the next state (newest-only in real time).
    for name in ('baseline', 'mrac'):
        values = status_values(last[name])
        assert values['unmatched_publishers'] == '2', (name, values)
        assert int(values['foreign_reference']) >= 1, (name, values)
        assert values['rejected_state'] == '0' and values['rejected_reference'] == '0', values
    assert status_values(last['reference'])['unmatched_publishers'] == '1'
    assert 'not of this graph' in sup.node_log('plant'), sup.node_log('plant')[-3000:]


# ---- item 2: a flood ----------------------------------------------------------------------------
def test_item2_a_flood_on_reference_is_contained_and_named(tmp_path):
    """
    Check that a flood on /reference is contained and named.

    A plain publisher floods /reference for 10 s as fast as one Python process can: missed steps
    within ``FLOOD_MISSED_SHARE`` of the steps of the clean run beside it, every step recorded,
    no MRAC loss, alpha within the clean run's envelope; the plant names a publisher not of this
    graph, not "another cg-mrac graph".
    """
    flood = Neighbour('flood', '--topic', '/reference', '--duration-s', '10',
                      '--match-timeout-s', '2')

    def during(sup: Supervised, t0: float) -> None:
        wait_until(lambda: time.monotonic() > t0 + 4.0, 10, 't = 4 s')
        flood.fire()

    try:
        (clean_code, clean, clean_text, _), (code, tested, text, sup) = _side_by_side(
            tmp_path, during, record=True)
    finally:
        report = flood.close()
    assert clean_code == 0, clean_text
    assert code == 0, text
    # a flood: 20x the loop's 100 Hz at least (91-102 k msg/s on an idle machine, bench)
    assert report.get('sent', 0) >= 20_000 and report['rate_hz'] >= 2_000, report
    missed, clean_missed = float(tested['missed_steps']), float(clean['missed_steps'])
    steps = float(tested['deadlines'])
    assert missed <= clean_missed + FLOOD_MISSED_SHARE * steps, (missed, clean_missed, steps)
    assert tested['mrac_losses'] == '0' and tested['fallback_steps'] == '0', tested
    _, flooded, _ = bag_columns(tmp_path / 'bag', '/plant/applied')
    assert len(flooded['alpha_true']) == int(tested['ticks']), (len(flooded['alpha_true']), tested)
    plant = sup.node_log('plant')
    assert 'publisher(s) not of this graph' in plant and '/neighbour on /reference' in plant, plant
    assert 'another cg-mrac graph' not in plant, plant
    # The envelope of the clean run (the same scenario, flown and recorded at the same time).
    _, ref, _ = bag_columns(tmp_path / 'clean_bag', '/plant/applied')
    assert np.max(np.abs(flooded['alpha_true'])) <= np.max(np.abs(ref['alpha_true'])) + 0.005
    assert np.max(np.abs(flooded['u_ad'])) <= np.max(np.abs(ref['u_ad'])) + 0.02


# ---- item 3: NaN --------------------------------------------------------------------------------
def _fake_controller(node, topic: str, nan_from: int, answered: list) -> None:
    """Answer every /plant/state as ``topic``'s controller would: 0.001, then NaN from step k."""
    pub = node.create_publisher(JointState, topic, publisher_qos(topic))

    def on_state(msg: JointState) -> None:
        k = stamp_to_ns(msg.header.stamp) // int(DT * S)
        value = math.nan if k >= nan_from else 0.001
        out = JointState(header=msg.header, name=list(FIELDS[topic]),
                         position=[value] + [0.0] * (len(FIELDS[topic]) - 1))
        pub.publish(out)
        answered.append(k)
    node.create_subscription(JointState, '/plant/state', on_state, publisher_qos('/plant/state'))


def test_item3_an_mrac_that_sends_only_nan_is_lost_and_the_plant_flies_on_u_bl(tmp_path):
    """Real time: from step 300 every u_ad is NaN; within mrac_timeout_s: fallback, mrac_ok 0."""
    answered: list[int] = []
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=8.0, plant={'dt_s': DT})
    params = build_params(scenario=scenario, mode='realtime')
    probe = Probe(('/plant/applied',), name='mrac',
                  setup=lambda n: _fake_controller(n, '/mrac/output', 300, answered))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all(skip=('mrac',))
            graph.procs['plant'].wait(timeout=180)
            code, log = graph.procs['plant'].returncode, graph.log('plant')
        t, ok = probe.column('/plant/applied', 'mrac_ok')
        _, u_ad = probe.column('/plant/applied', 'u_ad')
    finally:
        probe.close()
    assert code == 0, log
    assert 'mrac lost: every u_ad rejected for 1.0 s' in log, log
    k = t // int(DT * S)
    assert np.all(u_ad[(k > 50) & (k < 290)] == 0.001)  # the fake MRAC's good answers
    late = k >= 300 + 150  # 1 s timeout + margin for a loaded machine
    assert late.sum() > 100
    assert np.all(ok[late] == 0.0) and np.all(u_ad[late] == 0.0), (ok[late], u_ad[late])
    assert 'mrac back' not in log


def test_item3_a_baseline_that_sends_only_nan_ends_the_run_with_exit_3(tmp_path):
    """Lock-step: the stand-in keeps the loop going, but only for baseline_timeout_s."""
    answered: list[int] = []
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=600.0, plant={'dt_s': DT})
    params = build_params(scenario=scenario, mrac=False, sets=['plant.baseline_timeout_s=2.0'])
    probe = Probe((), name='baseline',
                  setup=lambda n: _fake_controller(n, '/baseline/output', 50, answered))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start('reference')
            graph.start('plant')
            graph.procs['plant'].wait(timeout=180)
            code, log = graph.procs['plant'].returncode, graph.log('plant')
    finally:
        probe.close()
    assert code == EXIT_BASELINE_LOST, log
    assert 'baseline lost: every u_bl rejected for 2.0 s' in log, log
    assert max(answered) < 60_000  # not the whole 600 s on stand-ins


def _fake_plant(node, states: dict[int, tuple[float, float]], got: dict) -> None:
    """Play the plant in lock-step: send y_k, wait for the MRAC's answer, send y_k+1."""
    pub = node.create_publisher(JointState, '/plant/state', publisher_qos('/plant/state'))
    order = sorted(states)

    def send(k: int) -> None:
        msg = JointState(name=list(FIELDS['/plant/state']), position=list(states[k]))
        msg.header.frame_id = 'run-0000f00d'
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k * int(DT * S), S)
        pub.publish(msg)

    def on_mrac(msg: JointState) -> None:
        k = stamp_to_ns(msg.header.stamp) // int(DT * S)
        got[k] = tuple(msg.position)
        if k != order[-1]:
            send(order[order.index(k) + 1])
    node.create_subscription(JointState, '/mrac/output', on_mrac, publisher_qos('/mrac/output'))
    node.create_timer(0.5, lambda: send(0) if not got else None)


def test_item3_a_law_whose_state_turns_nonfinite_is_reset_and_sends_no_nan(tmp_path):
    """A sensed alpha of 1e300 (finite, absurd) overflows the gains: reset, ERROR, counted."""
    got: dict[int, tuple] = {}
    states = {k: (0.01 * math.sin(k), 0.0) for k in range(40)}
    states[10] = (1e300, 0.0)
    scenario = SCENARIOS['fig3_aft'].replace(duration_s=1.0, plant={'dt_s': DT})
    params = build_params(scenario=scenario, sets=['mrac.epsilon=0.0'])
    probe = Probe((), name='plant', setup=lambda n: _fake_plant(n, states, got))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start('reference')
            graph.start('mrac')
            wait_until(lambda: len(got) == len(states), 120, 'the MRAC to answer 40 states')
            wait_until(lambda: any(s.name == 'mrac' and s.level == DiagnosticStatus.ERROR
                                   for _, s in probe.statuses), 30, 'its ERROR status')
            log = graph.log('mrac')
        error = next(s for _, s in probe.statuses
                     if s.name == 'mrac' and s.level == DiagnosticStatus.ERROR)
    finally:
        probe.close()
    values = np.array([got[k] for k in sorted(got)])
    assert np.isfinite(values).all(), values[~np.isfinite(values).all(axis=1)]
    fields = FIELDS['/mrac/output']
    gains = values[:, [fields.index('K_alpha'), fields.index('K_alphadot'), fields.index('K_r')]]
    assert np.all(gains[11] == 0.0), gains[9:13]  # reset after the absurd sample
    assert np.any(gains[20:] != 0.0)  # and adapting again from zero
    assert status_values(error)['nonfinite_resets'] == '1'
    assert 'non-finite law state after the sample at t = 0.100 s' in log and 'ERROR' in log, log


def test_item3_a_subnormal_parameter_is_refused_alike_by_supervisor_node_and_live_set(tmp_path):
    """eps_p = 1e-310: one reason, before anything starts; 1e3 (text) is 1000.0 everywhere."""
    sup = subprocess.run([str(find_executable('cg_bringup', 'supervisor')), '--set',
                          'mrac.eps_p=1e-310', '--log-dir', str(tmp_path / 'sup')],
                         capture_output=True, text=True, timeout=120)
    assert sup.returncode == EXIT_BAD_PARAMETERS, sup.stderr
    lines = sup.stderr.strip().splitlines()
    assert len(lines) == 1 and 'eps_p must be 0 or at least' in lines[0], sup.stderr
    assert 'started' not in sup.stderr
    node = subprocess.run([str(find_executable('cg_mrac', 'mrac_node')), '--ros-args', '-p',
                           'eps_p:=1e-310'], capture_output=True, text=True, timeout=120)
    assert node.returncode == EXIT_BAD_PARAMETERS, node.stderr
    assert 'eps_p must be 0 or at least' in node.stderr, node.stderr
    assert 'Traceback' not in node.stderr
    probe = Probe(())
    try:
        with NodeProcesses(build_params(), tmp_path) as graph:
            graph.start('mrac')
            (tiny,) = probe.set_parameters('mrac', [Parameter('eps_p', Parameter.Type.DOUBLE,
                                                              5e-324)])
            (text,) = probe.set_parameters('mrac', [Parameter('gamma_z', Parameter.Type.STRING,
                                                              '1e3')])
            (value,) = probe.call(__import__('rcl_interfaces.srv', fromlist=['GetParameters'])
                                  .GetParameters, '/mrac/get_parameters',
                                  __import__('rcl_interfaces.srv', fromlist=['GetParameters'])
                                  .GetParameters.Request(names=['gamma_z'])).values
    finally:
        probe.close()
    assert not tiny.successful and 'eps_p must be 0 or at least' in tiny.reason, tiny.reason
    assert text.successful, text.reason
    assert value.double_value == 1000.0
    assert build_params(sets=['mrac.gamma_z=1e3'])['mrac']['ros__parameters']['gamma_z'] == 1000.0


# ---- item 4: the plant stalls -----------------------------------------------------------------
def test_item4_a_plant_stopped_for_5_s_and_3_s_blames_no_controller(tmp_path):
    with Supervised(tmp_path, *REALTIME, '--duration-s', '25') as sup:
        t0 = _stepping_since(sup)
        plant = sup.pids()['plant']
        for start, length in ((3.0, 5.0), (12.0, 3.0)):
            wait_until(lambda s=start: time.monotonic() > t0 + s, 60, f't = {start} s')
            os.kill(plant, signal.SIGSTOP)
            time.sleep(length)
            os.kill(plant, signal.SIGCONT)
        code = sup.wait(180)
        text, log = sup.text(), sup.node_log('plant')
    assert code == 0, text
    assert 'baseline lost' not in log and 'mrac lost' not in log, log
    stalls = [ln for ln in log.splitlines() if 'plant stalled for' in ln]
    assert len(stalls) == 2, stalls
    lengths = [float(ln.split('plant stalled for ')[1].split(' s')[0]) for ln in stalls]
    assert 4.9 <= lengths[0] <= 6.5 and 2.9 <= lengths[1] <= 4.5, lengths
    summary = plant_summary(log)
    assert summary['stalls'] == '2' and summary['fallback_steps'] == '0', summary
    # Both controllers answered again after each stall (the 5 s one outlasts the 4 s DDS
    # participant lease: they matched the plant again first).
    for what in ('u_bl', 'u_ad'):
        assert log.count(f'{what} back ') == 2, log


# ---- item 5: what a bag holds besides the run -------------------------------------------------
def test_item5_a_stray_and_a_20mb_message_in_a_bag_leave_it_analysable_and_replayable(tmp_path):
    """
    Check that a stray and a 20 MB message leave a bag analysable and replayable.

    Recorded lock-step run with, on /plant/state, one message with other field names (no run
    id), one with the run's id but other field names, and a 20 MB one: analyse and replay
    leave them out with a count and a short notice, and read the run's own samples.
    """
    bag = tmp_path / 'bag'
    strays = [Neighbour('stray', '--topic', '/plant/state', '--names-list', 'x',
                        '--stamp-s', '0.5', '--node-name', 'stray0'),
              Neighbour('oversized', '--topic', '/plant/state', '--node-name', 'stray1')]
    with Supervised(tmp_path / 'log', '--scenario', 'fig3_aft', '--set', f'plant.dt_s={DT}',
                    '--duration-s', '30', '--record', str(bag)) as sup:
        _stepping_since(sup)
        time.sleep(2.0)
        for stray in strays:
            stray.fire()
        run_id = sup.text().split('run ')[1].split(' ')[0]
        own = Neighbour('stray', '--topic', '/plant/state', '--names-list', 'alpha', 'x',
                        '--stamp-s', '1.0', '--frame-id', run_id, '--node-name', 'stray2',
                        '--after-s', '0')
        strays.append(own)
        code = sup.wait(300)
    reports = [s.close() for s in strays]
    assert code == 0, sup.text()
    assert [r.get('sent') for r in reports] == [1, 1, 1], reports
    analyse = subprocess.run([str(find_executable('cg_analysis', 'analyse')), str(bag),
                              '--no-fig2', '--out', str(tmp_path / 'analysis')],
                             capture_output=True, text=True, timeout=300)
    assert analyse.returncode == 0, analyse.stderr[:2000]
    notices = [ln for ln in analyse.stderr.splitlines() if 'left out' in ln]
    assert any('left out 2 message(s) of other graphs or senders' in n for n in notices), notices
    assert any('left out 1 undecodable message(s) of this run' in n for n in notices), notices
    assert max(len(ln) for ln in analyse.stderr.splitlines()) < 600
    assert len(analyse.stdout) < 20_000
    expected = SCENARIOS['fig3_aft'].replace(duration_s=30.0, plant={'dt_s': DT})
    t, cols, _ = bag_columns(bag, '/plant/applied')
    assert len(t) == expected.n_steps
    replay = subprocess.run([str(find_executable('cg_recording', 'replay')), str(bag),
                             '--topics', '/plant/state', '/reference', '--rate', '0'],
                            capture_output=True, text=True, timeout=300)
    assert replay.returncode == 0, replay.stderr[:2000]
    assert 'left out 2 message(s) of other graphs or senders' in replay.stderr, replay.stderr
    assert 'left out 1 undecodable message(s) of this run' in replay.stderr, replay.stderr
    assert max(len(ln) for ln in replay.stderr.splitlines()) < 600
    sent = int((replay.stderr + replay.stdout).split('/plant/state ')[-1].split(',')[0].split()[0])
    from mcap_ros2.reader import read_ros2_messages  # an independent reader: every message
    frames = [m.ros_msg.header.frame_id for m in
              read_ros2_messages(str(next(bag.glob('*.mcap'))), topics=['/plant/state'])]
    assert len(frames) == sum(f == run_id for f in frames) + 2  # the bag holds all of them
    # replayed: the run's own states, less the one of its id that is not a state
    assert sent == sum(f == run_id for f in frames) - 1 >= expected.n_steps


if __name__ == '__main__':  # pragma: no cover
    sys.exit(pytest.main([__file__, '-v']))
