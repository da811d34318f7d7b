"""
Recorder: the highest message rate it records with zero loss, and the bytes/s it writes.

A publisher process sends sensor_msgs/JointState (the 6 fields of /plant/applied, reliable,
keep-last 1000) on /bench/rec at a set rate for a few seconds; the subscriber is either the
project's ``recorder`` (bag read back with ``rosbags``) or the reference, a bare rclpy raw
subscriber that only counts (same QoS, EventsExecutor in a spin_once loop). The sweep goes up in
rate; the figure is the highest rate at which every message sent arrived.
(``recorder_rate.py``, by the recorder's author, loads the recorder with the graph's own 6
per-step topics instead.) ``--compare-take`` sweeps the recorder twice in one run instead:
taking queued messages in batches (``recorder_node.take_serialized``, the default) and with
``batch_take:=false`` (the executor delivers every message: public rclpy API only).

Run alone::

    ./run.sh exec python bench/bench_recorder.py [--rates 1000,2000,5000,10000] [--seconds 5]
    ./run.sh exec python bench/bench_recorder.py --compare-take [--rates ...]
"""
from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import shutil
import signal
import sys
import tempfile
import time

from benchlib import print_table, ros_env, Row, spawn, stop, wait_json

__all__ = ['KINDS', 'one_rate', 'rows', 'sweep', 'take_rows']

TOPIC = '/bench/rec'
FIELDS6 = ['u', 'u_bl', 'u_ad', 'alpha_true', 'q_true', 'cg_s']
#: The graph's per-step load at the lock-step target: 3,000 steps/s x 7 recorded messages.
TARGET_MSG_PER_S = 21000.0
#: Subscriber kind -> the recorder's extra ROS arguments (None: the bare raw subscriber).
KINDS: dict[str, list[str] | None] = {
    'bare': None,
    'recorder': [],
    'recorder-executor': ['-p', 'batch_take:=false'],
}


def _qos(depth: int):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def _publisher(rate: float, seconds: float) -> None:
    import rclpy
    from rclpy.duration import Duration
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_rec_pub')
    pub = node.create_publisher(JointState, TOPIC, _qos(1000))
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # let the subscriber finish setting up
    msg = JointState()
    msg.name = FIELDS6
    n = int(rate * seconds)
    t0 = time.perf_counter()
    for k in range(n):
        due = t0 + k / rate
        while True:
            now = time.perf_counter()
            if now >= due:
                break
            if due - now > 0.002:
                time.sleep(due - now - 0.001)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1_000_000_000)
        msg.position = [0.001 * k, 0.1, 0.2, 0.3, 0.4, 0.5]
        pub.publish(msg)
    wall = time.perf_counter() - t0
    pub.wait_for_all_acked(Duration(seconds=5.0))
    print(json.dumps({'sent': n, 'wall_s': wall, 'achieved': n / wall}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def _bare() -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_rec_bare')
    count = {'n': 0, 'bytes': 0}

    def on_raw(data: bytes) -> None:
        count['n'] += 1
        count['bytes'] += len(data)

    node.create_subscription(JointState, TOPIC, on_raw, _qos(10000), raw=True)
    ex = EventsExecutor()
    ex.add_node(node)
    print(json.dumps({'ready': True}), flush=True)
    try:
        while rclpy.ok():  # EventsExecutor.spin() delivers nothing here: spin_once loop
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps({'received': count['n'], 'bytes': count['bytes']}), flush=True)


def _bag_count(bag: Path) -> tuple[int, int]:
    """(messages on TOPIC, size of the bag's files in bytes), read with rosbags."""
    from rosbags.highlevel import AnyReader
    n = 0
    with AnyReader([bag]) as reader:
        for conn, _t, _raw in reader.messages():
            n += conn.topic == TOPIC
    size = sum(p.stat().st_size for p in bag.iterdir() if p.is_file())
    return n, size


def one_rate(kind: str, rate: float, seconds: float) -> dict:
    """Run one publisher at ``rate`` against ``kind`` (one of ``KINDS``); count arrivals."""
    env = ros_env()
    me = os.path.abspath(__file__)
    bag = None
    if kind == 'bare':
        sub = spawn([sys.executable, me, '--role', 'bare'], env)
        wait_json(sub, 30)
    else:
        from cg_bringup.graph import find_executable
        bag = Path(tempfile.mkdtemp(prefix='cg_bench_rec_')) / 'bag'
        sub = spawn([str(find_executable('cg_recording', 'recorder')), '--ros-args',
                     '-p', f'output_dir:={bag}', '-p', f'topics:=[{TOPIC}]', *KINDS[kind]],
                    env)
    pub = spawn([sys.executable, me, '--role', 'pub', '--rate', str(rate),
                 '--seconds', str(seconds)], env)
    got: dict = {}
    took: dict = {}
    try:
        sent = wait_json(pub, seconds * 4 + 60)
        time.sleep(1.0)
    finally:
        stop([pub], signal.SIGINT)
        if kind == 'bare':
            sub.send_signal(signal.SIGINT)
            got = wait_json(sub, 20)
            stop([sub])
        else:
            took = stop([sub], signal.SIGINT, 30.0)
    out = {'kind': kind, 'rate': rate, 'sent': sent['sent'], 'achieved': sent['achieved']}
    if kind == 'bare':
        out.update(received=got['received'], bytes_per_s=got['bytes'] / sent['wall_s'])
    else:
        try:
            n, size = _bag_count(bag)
        except Exception as err:  # noqa: BLE001 - an unreadable bag counts as nothing recorded
            n, size = 0, 0
            out['error'] = str(err)[:80]
        out.update(received=n, bytes_per_s=size / sent['wall_s'], bag_bytes=size,
                   exit_s=next(iter(took.values())))
        shutil.rmtree(bag.parent, ignore_errors=True)
    out['lost'] = out['sent'] - out['received']
    return out


def sweep(kind: str, rates: list[float], seconds: float) -> list[dict]:
    """``one_rate`` for each rate, stopping after the first rate that lost messages."""
    out = []
    for rate in rates:
        res = one_rate(kind, rate, seconds)
        print(f'  {kind:17s} {rate:8.0f}/s: sent {res["sent"]} (achieved '
              f'{res["achieved"]:.0f}/s), received {res["received"]}, lost {res["lost"]}',
              file=sys.stderr, flush=True)
        out.append(res)
        if res['lost'] != 0:
            break
    return out


def _best(results: list[dict]) -> dict | None:
    ok = [r for r in results if r['lost'] == 0]
    return max(ok, key=lambda r: r['achieved']) if ok else None


def _loss_note(results: list[dict], rates: list[float]) -> str:
    first = next((x for x in results if x['lost']), None)
    if first is None:
        return f'no loss up to {rates[-1]:.0f}/s asked'
    return f"lost {first['lost']}/{first['sent']} at {first['rate']:.0f}/s"


def rows(quick: bool = False, rates: list[float] | None = None,
         seconds: float | None = None) -> list[Row]:
    """Rows: highest zero-loss rate and bytes/s, recorder vs the bare raw subscriber."""
    rates = rates or ([2000.0, 10000.0] if quick
                      else [1000.0, 2000.0, 5000.0, 10000.0, 20000.0, 40000.0])
    seconds = seconds or (3.0 if quick else 5.0)
    bare = sweep('bare', rates, seconds)
    rec = sweep('recorder', rates, seconds)
    b, r = _best(bare), _best(rec)
    r_rate = r['achieved'] if r else 0.0
    return [Row('recorder: highest zero-loss rate (msg/s)', r_rate,
                'bare raw subscriber', b['achieved'] if b else math.nan,
                f'>= {TARGET_MSG_PER_S:,.0f} (7 msgs x 3,000 steps/s)',
                r_rate >= TARGET_MSG_PER_S,
                f'recorder {_loss_note(rec, rates)}; bare {_loss_note(bare, rates)}'),
            Row('recorder: bytes/s written at that rate', r['bytes_per_s'] if r else 0.0,
                'bare subscriber: bytes/s received', b['bytes_per_s'] if b else math.nan,
                note='bag files size / publish time (zstd chunks)')]


def take_rows(rates: list[float], seconds: float) -> list[Row]:
    """One row: the recorder's zero-loss rate, batch take vs every message through the executor."""
    batch = sweep('recorder', rates, seconds)
    executor = sweep('recorder-executor', rates, seconds)
    b, e = _best(batch), _best(executor)
    return [Row('recorder, batch take (take_serialized): highest zero-loss rate (msg/s)',
                b['achieved'] if b else 0.0,
                'recorder, batch_take false (executor delivers each message)',
                e['achieved'] if e else math.nan, '', None,
                f'batch {_loss_note(batch, rates)}; executor {_loss_note(executor, rates)}')]


def main(argv: list[str] | None = None) -> None:
    """Command line: the sweep, or one role (used by the sweep)."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--role', choices=('pub', 'bare'))
    p.add_argument('--rate', type=float, default=1000.0)
    p.add_argument('--seconds', type=float, default=5.0)
    p.add_argument('--rates', default='1000,2000,5000,10000,20000,40000')
    p.add_argument('--compare-take', action='store_true',
                   help='sweep the recorder with and without batch take, side by side')
    a = p.parse_args(argv)
    rates = [float(x) for x in a.rates.split(',')]
    if a.role == 'pub':
        _publisher(a.rate, a.seconds)
    elif a.role == 'bare':
        _bare()
    elif a.compare_take:
        print_table(take_rows(rates, a.seconds))
    else:
        print_table(rows(rates=rates, seconds=a.seconds))


if __name__ == '__main__':
    main()
