"""Real-time mode at 500 Hz and 1 kHz (and 200 Hz): latency state -> both controls, missed steps.

The plant steps on a wall-clock timer (zero-order hold of the latest inputs) and measures, per
step, the time from its /plant/state publication to the receipt of both u_bl and u_ad stamped
with that step; a step whose inputs were not in by the next tick is missed. The figures are
what the plant reports in its shutdown summary (p50 / p99 / max latency, missed_deadlines /
ticks). The reference, measured in the same run, is the plain 3-process rclpy ping-pong
(``ref_pingpong.py``, EventsExecutor spin_once loop, serialised bytes: as the nodes do): its
per-round trip latency is what Python + Fast DDS gives without any graph logic.

Run alone::

    ./run.sh exec python bench/bench_realtime.py [--seconds 60] [--rates 500,1000]
"""
from __future__ import annotations

import argparse
import math

from benchlib import Row, print_table
from graphrun import cleanup, run_graph_bench
import ref_pingpong

__all__ = ['realtime', 'rows']

TARGET_P99_US = 1000.0
TARGET_MISSED = 0.001


def realtime(rate_hz: float, seconds: float, record: bool = False) -> dict:
    """One real-time run at ``rate_hz`` (dt = 1 / rate) for ``seconds``; the plant's summary."""
    dt = 1.0 / rate_hz
    run = run_graph_bench(mode='realtime', duration_s=seconds, sets=(f'plant.dt_s={dt!r}',),
                          timeout_s=seconds * 3 + 120)
    s = run.summary
    ticks = float(s.get('ticks', 0.0) or 0.0)
    missed = float(s.get('missed_deadlines', math.nan))
    out = {'rate_hz': rate_hz, 'code': run.code, 'ticks': ticks, 'missed': missed,
           'missed_share': missed / ticks if ticks else math.nan,
           'p50_us': float(s.get('latency_p50_us', math.nan)),
           'p99_us': float(s.get('latency_p99_us', math.nan)),
           'max_us': float(s.get('latency_max_us', math.nan)),
           'max_tick_late_us': float(s.get('max_tick_late_us', math.nan)),
           'log_dir': str(run.log_dir)}
    if run.code == 0:
        cleanup(run)
    return out


def rows(quick: bool = False, seconds: float | None = None,
         rates: tuple[float, ...] = (200.0, 500.0, 1000.0)) -> list[Row]:
    """Rows per rate: p50, p99 (vs ping-pong p99), max latency, missed share."""
    seconds = seconds or (10.0 if quick else 60.0)
    pp = ref_pingpong.measure(2000 if quick else 5000, 'events_once', messages='raw')
    out: list[Row] = []
    for rate in rates:
        r = realtime(rate, seconds)
        tag = f'real time {rate:g} Hz, {seconds:g} s'
        at_1k = rate >= 1000.0
        note = (f"exit {r['code']}, {r['ticks']:.0f} ticks, worst tick late "
                f"{r['max_tick_late_us']:.0f} us")
        out += [
            Row(f'{tag}: latency p50 (us)', r['p50_us'], 'ping-pong p50 (us)', pp['p50_us'],
                note=note),
            Row(f'{tag}: latency p99 (us)', r['p99_us'], 'ping-pong p99 (us)', pp['p99_us'],
                f'<= {TARGET_P99_US:.0f} us' if at_1k else '',
                (r['p99_us'] <= TARGET_P99_US) if at_1k else None),
            Row(f'{tag}: latency max (us)', r['max_us'], 'ping-pong max (us)', pp['max_us']),
            Row(f'{tag}: missed steps (%)', 100 * r['missed_share'],
                target=f'<= {100 * TARGET_MISSED:g} %' if at_1k else '',
                passed=(r['missed_share'] <= TARGET_MISSED) if at_1k else None,
                note=f"{r['missed']:.0f} of {r['ticks']:.0f}"),
        ]
    return out


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=60.0)
    p.add_argument('--rates', default='200,500,1000')
    a = p.parse_args(argv)
    print_table(rows(seconds=a.seconds, rates=tuple(float(x) for x in a.rates.split(','))))


if __name__ == '__main__':
    main()
