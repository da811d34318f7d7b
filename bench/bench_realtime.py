"""
Real-time mode at 500 Hz and 1 kHz (and 200 Hz): latency state -> both controls, missed steps.

The plant steps in a thread of its own on absolute deadlines (zero-order hold of the latest
inputs) and measures, per step, the time from its /plant/state publication to the receipt of
both u_bl and u_ad stamped with that step. Missed steps: ticks at which the controls of the step
before were not both in, plus deadlines the loop skipped (a step ended after them), out of all
deadlines. The figures are what the plant reports in its shutdown summary
(``cg_plant.latency``). Each rate runs plain and, with ``--record``, with the recorder (the bag
read back: /plant/state and /plant/applied must hold every step), and with ``--rt`` once more
with the real-time settings (``RT_SETS``: SCHED_FIFO for the control nodes, memory locked; the
recorder stays on the normal scheduler), and with ``--ahead W`` each recorded run once more with
the reference node publishing r W samples ahead (``reference.ahead_samples``: the controllers
then have r_k before y_k comes, so the critical path is plant -> controllers -> plant). The
reference, measured in the same run, is the plain
3-process rclpy ping-pong (``ref_pingpong.py``, EventsExecutor spin_once loop, serialised bytes:
as the nodes do): its per-round-trip latency is what Python + Fast DDS gives without any graph
logic.

Run alone::

    ./run.sh exec python bench/bench_realtime.py [--seconds 60] [--rates 500,1000] [--record]
        [--rt] [--ahead 50]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
import shutil
import tempfile

from bench_lockstep import bag_counts
from benchlib import print_table, Row
from graphrun import cleanup, CpuSampler, run_graph_bench
import ref_pingpong

__all__ = ['realtime', 'rows']

TARGET_P99_US = 1000.0
TARGET_MISSED = 0.001


#: The real-time settings of the ``rt`` rows: the loop above its inputs, the reference lowest.
RT_SETS = ('plant.rt_priority=80', 'baseline.rt_priority=79', 'mrac.rt_priority=79',
           'reference.rt_priority=70', 'plant.lock_memory=true', 'baseline.lock_memory=true',
           'mrac.lock_memory=true', 'reference.lock_memory=true')
#: Topics the plant publishes once per step whatever the controllers do.
PLANT_TOPICS = ('/plant/state', '/plant/applied')


def realtime(rate_hz: float, seconds: float, record: bool = False, rt: bool = False,
             ahead: int = 1) -> dict:
    """One real-time run at ``rate_hz`` (dt = 1 / rate) for ``seconds``; the plant's summary."""
    dt = 1.0 / rate_hz
    sets = (f'plant.dt_s={dt!r}', f'reference.ahead_samples={ahead}') + (RT_SETS if rt else ())
    bag = Path(tempfile.mkdtemp(prefix='cg_bench_rt_bag_')) / 'bag' if record else None
    cpu = CpuSampler(5 if record else 4)
    run = run_graph_bench(mode='realtime', duration_s=seconds,
                          sets=sets,
                          record=bag, timeout_s=seconds * 3 + 120, on_running=cpu, poll_s=0.5)
    s = run.summary
    deadlines = float(s.get('deadlines', 0.0) or 0.0)
    missed = float(s.get('missed_steps', math.nan))
    out = {'rate_hz': rate_hz, 'record': record, 'rt': rt, 'ahead': ahead, 'code': run.code,
           'ticks': float(s.get('ticks', 0.0) or 0.0), 'deadlines': deadlines, 'missed': missed,
           'missed_share': missed / deadlines if deadlines else math.nan,
           'late_controls': float(s.get('missed_deadlines', math.nan)),
           'skipped': float(s.get('skipped_deadlines', math.nan)),
           'overruns': float(s.get('overruns', math.nan)),
           'p50_us': float(s.get('latency_p50_us', math.nan)),
           'p99_us': float(s.get('latency_p99_us', math.nan)),
           'max_us': float(s.get('latency_max_us', math.nan)),
           'wake_p99_us': float(s.get('wake_late_p99_us', math.nan)),
           'max_tick_late_us': float(s.get('max_tick_late_us', math.nan)),
           'rt_granted': f"{s.get('rt_scheduler')}/{s.get('rt_mlockall')}",
           'cpu_by_node': cpu.per_node(), 'cores': cpu.cores(), 'log_dir': str(run.log_dir)}
    if bag is not None:
        n = int(round(seconds * rate_hz))
        try:
            counts = bag_counts(bag)
        except Exception as err:  # noqa: BLE001 - a broken bag is a result too
            counts, out['bag_error'] = {}, str(err)
        out['counts'] = counts
        out['lost'] = sum(max(0, n - counts.get(t, 0)) for t in PLANT_TOPICS)
        shutil.rmtree(bag.parent, ignore_errors=True)
    if run.code == 0:
        cleanup(run)
    return out


def _tag(rate: float, seconds: float, record: bool, rt: bool, ahead: int = 1) -> str:
    return (f"real time {rate:g} Hz, {seconds:g} s{', recorder' if record else ''}"
            f"{', RT settings' if rt else ''}{f', reference {ahead} ahead' if ahead > 1 else ''}")


def rows(quick: bool = False, seconds: float | None = None,
         rates: tuple[float, ...] = (200.0, 500.0, 1000.0), record: bool = False,
         rt: bool = False, ahead: int | None = None) -> list[Row]:
    """
    Rows per rate and variant: p50, p99 (vs ping-pong), max, missed share.

    Variants: plain; with the recorder (``record``); each of those with the RT settings
    (``rt``); each recorded one with the reference ``ahead`` samples ahead.
    """
    seconds = seconds or (10.0 if quick else 60.0)
    pp = ref_pingpong.measure(2000 if quick else 5000, 'events_once', messages='raw')
    variants = [(False, False, 1)] + ([(True, False, 1)] if record else [])
    if rt:
        variants += [(rec, True, 1) for rec, _, _ in list(variants)]
    if ahead and ahead > 1:
        variants += [(rec, with_rt, ahead) for rec, with_rt, _ in list(variants) if rec]
    out: list[Row] = []
    for rate in rates:
        for rec, with_rt, w in variants:
            out += _rows_of(realtime(rate, seconds, rec, with_rt, w), pp, seconds)
    return out


def _rows_of(r: dict, pp: dict, seconds: float) -> list[Row]:
    rate = r['rate_hz']
    tag = _tag(rate, seconds, r['record'], r['rt'], r['ahead'])
    at_1k = rate >= 1000.0
    cpu = ', '.join(f'{k} {v:.2f}' for k, v in sorted(r['cpu_by_node'].items()))
    note = (f"exit {r['code']}, {r['ticks']:.0f} ticks, wake-up p99 {r['wake_p99_us']:.0f} us, "
            f"max {r['max_tick_late_us']:.0f} us; RT {r['rt_granted']}")
    lost = r.get('lost')
    missed_note = (f"{r['missed']:.0f} of {r['deadlines']:.0f}: {r['late_controls']:.0f} late "
                   f"controls, {r['skipped']:.0f} skipped ({r['overruns']:.0f} overruns)"
                   + (f'; bag lost {lost}' if lost is not None else ''))
    return [
        Row(f'{tag}: latency p50 (us)', r['p50_us'], 'ping-pong p50 (us)', pp['p50_us'],
            note=note),
        Row(f'{tag}: latency p99 (us)', r['p99_us'], 'ping-pong p99 (us)', pp['p99_us'],
            f'<= {TARGET_P99_US:.0f} us' if at_1k else '',
            (r['p99_us'] <= TARGET_P99_US) if at_1k else None,
            note=f"CPU cores {r['cores']:.2f} ({cpu})"),
        Row(f'{tag}: latency max (us)', r['max_us'], 'ping-pong max (us)', pp['max_us']),
        Row(f'{tag}: missed steps (%)', 100 * r['missed_share'],
            target=f'<= {100 * TARGET_MISSED:g} %' if at_1k else '',
            passed=(r['missed_share'] <= TARGET_MISSED and not lost) if at_1k else None,
            note=missed_note),
    ]


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=60.0)
    p.add_argument('--rates', default='200,500,1000')
    p.add_argument('--record', action='store_true', help='also with the recorder')
    p.add_argument('--rt', action='store_true', help='also with the real-time settings')
    p.add_argument('--ahead', type=int, metavar='W',
                   help='also each recorded run with the reference W samples ahead')
    p.add_argument('--json', help='write the rows there too')
    a = p.parse_args(argv)
    table = rows(seconds=a.seconds, rates=tuple(float(x) for x in a.rates.split(',')),
                 record=a.record, rt=a.rt, ahead=a.ahead)
    print_table(table)
    if a.json:
        import dataclasses
        import json
        with open(a.json, 'w', encoding='utf-8') as handle:
            json.dump([dataclasses.asdict(r) for r in table], handle, indent=1)


if __name__ == '__main__':
    main()
