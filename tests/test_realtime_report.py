"""
The plant's real-time report in a real graph: on /diagnostics and in the summary, consistent.

One short real-time run under the supervisor (200 Hz, 4 s), with real-time settings asked for
the plant: a SCHED_FIFO priority (granted where the OS allows it, else refused with a WARN) and
a CPU that does not exist (always refused, with a WARN): the run completes normally either way
and the report says what was granted.
"""
from __future__ import annotations

import os
import resource

from cg_common.rt_settings import RtGrant
from graph_helpers import Probe, Supervised, wait_until
import pytest

pytestmark = [pytest.mark.graph]

DT = 0.005
DURATION_S = 4.0
#: The report's keys (cg_plant.latency.LatencyStats.summary, then the RT grant).
REPORT = ['period_us', 'latency_samples', 'latency_min_us', 'latency_mean_us', 'latency_p50_us',
          'latency_p99_us', 'latency_max_us', 'wake_late_p50_us', 'wake_late_p99_us',
          'max_tick_late_us', 'ticks', 'deadlines', 'missed_deadlines', 'skipped_deadlines',
          'overruns', 'missed_steps', 'missed_steps_pct'] + [k for k, _ in RtGrant().values()]


def fifo_allowed() -> bool:
    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] >= 10


def summary(text: str) -> dict[str, str]:
    line = [ln for ln in text.splitlines() if 'summary:' in ln][-1]
    return dict(item.strip().partition('=')[::2] for item in line.split('summary:', 1)[1]
                .split(','))


def check_report(values: dict[str, str], *, complete: bool) -> None:
    assert [k for k in values if k in REPORT] == REPORT
    num = {k: float(values[k]) for k in REPORT[:-3]}
    assert num['period_us'] == pytest.approx(DT * 1e6)
    assert num['deadlines'] == num['ticks'] + num['skipped_deadlines']
    assert num['missed_steps'] == num['missed_deadlines'] + num['skipped_deadlines']
    assert num['overruns'] <= num['skipped_deadlines']
    if num['deadlines']:
        assert num['missed_steps_pct'] == pytest.approx(
            100 * num['missed_steps'] / num['deadlines'], abs=1e-3)
    assert 0 < num['latency_samples'] <= num['ticks'] + 1
    assert (0 < num['latency_min_us'] <= num['latency_p50_us'] <= num['latency_p99_us']
            <= num['latency_max_us'])
    assert num['latency_min_us'] <= num['latency_mean_us'] <= num['latency_max_us']
    assert 0 <= num['wake_late_p50_us'] <= num['wake_late_p99_us'] <= num['max_tick_late_us']
    if complete:
        assert num['ticks'] == round(DURATION_S / DT)


@pytest.mark.timeout(240)
def test_realtime_report_on_diagnostics_and_in_the_summary(tmp_path):
    probe = Probe(topics=())
    try:
        with Supervised(tmp_path / 'log', '--mode', 'realtime', '--duration-s', str(DURATION_S),
                        '--set', f'plant.dt_s={DT}', '--set', 'plant.rt_priority=10',
                        '--set', 'plant.cpu_affinity=4095',
                        '--set', 'plant.diagnostics_period_s=0.5') as sup:
            code = sup.wait(180)
            text, plant = sup.text(), sup.node_log('plant')
        wait_until(lambda: probe.find_status('plant', 'run complete') is not None, 10.0,
                   'the final status on /diagnostics')
        # the newest status of the run itself: the first may come before the first answers
        running = probe.find_status('plant', 'running', last=True)
        final = probe.find_status('plant', 'run complete')
    finally:
        probe.close()
    assert code == 0, text
    # The refused setting: one WARN, the run went on.
    assert 'CPU affinity 4095 refused by the OS (Invalid argument)' in plant
    report = summary(plant)
    assert report['rt_affinity'] == 'refused: Invalid argument'
    if fifo_allowed():
        assert report['rt_scheduler'] == 'SCHED_FIFO 10'
    else:
        assert report['rt_scheduler'] == 'refused: Operation not permitted'
        assert 'SCHED_FIFO priority 10 refused by the OS' in plant
    assert report['rt_mlockall'] == 'off'
    check_report(report, complete=True)
    # /diagnostics: the same fields while running and in the final status, the final one equal
    # to the summary's counts.
    assert running is not None and final is not None
    live = {v.key: v.value for v in running.values}
    check_report(live, complete=False)
    last = {v.key: v.value for v in final.values}
    check_report(last, complete=True)
    for key in ('ticks', 'deadlines', 'missed_steps', 'latency_samples', 'rt_scheduler',
                'rt_affinity'):
        assert last[key] == report[key] or float(last[key]) == float(report[key]), key
    assert float(live['ticks']) <= float(last['ticks'])
