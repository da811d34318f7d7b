# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Replay a bag: republish its recorded (serialized) messages with their original timing.

Usage::

    replay BAG [--rate R] [--topics T [T ...]] [--clock HZ] [--wait-subscribers N]
           [--wait-timeout-s S] [--ros-args ...]

The pip path has no ``ros2 bag play``; this is its small counterpart. Messages go out in log-time
order, spaced as recorded (divided by ``--rate``; ``--rate 0`` sends as fast as possible), with the
QoS the original publishers offered (the channel's ``offered_qos_profiles``). ``--topics`` selects
topics; ``--clock HZ`` publishes /clock with the playback time at HZ (the recorded /clock is then
left out). ``--wait-subscribers N`` holds playback until every publisher has N subscribers.

Main use: feed a recorded /plant/state and /reference into a fresh MRAC node with other gains and
record its /mrac/output, to see offline what a tuning would have done::

    mrac_node --ros-args --params-file params.yaml -p gamma_z:=50.0 &
    recorder --ros-args -p output_dir:=retuned -p "topics:=['/mrac/output']" &
    replay run_bag --topics /plant/state /reference --wait-subscribers 1
"""
from __future__ import annotations

import argparse
from pathlib import Path
import sys
import time

from cg_bringup.bag_reader import BagError, find_mcap
from cg_bringup.recorder_node import message_class
import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
import yaml

__all__ = ['main', 'offered_profile', 'replay']


def offered_profile(qos_yaml: str) -> QoSProfile:
    """
    Return the publisher QoS for a channel's ``offered_qos_profiles``.

    The first offer is used (reliable, volatile when the bag holds none). Discovery does not
    report the publisher's history depth (bags hold 0), so the replay keeps 1000 samples.
    """
    offers = yaml.safe_load(qos_yaml) if qos_yaml else None
    first = offers[0] if offers else {}
    depth = int(first.get('depth') or 1000)
    rel = (ReliabilityPolicy.BEST_EFFORT if first.get('reliability') == 'best_effort'
           else ReliabilityPolicy.RELIABLE)
    dur = (DurabilityPolicy.TRANSIENT_LOCAL if first.get('durability') == 'transient_local'
           else DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1), reliability=rel,
                      durability=dur)


def _channels(mcap_path: Path) -> dict[str, tuple[str, str]]:
    """Topic -> (type, offered_qos_profiles YAML), from the summary or a linear scan."""
    from mcap.reader import make_reader

    with open(mcap_path, 'rb') as handle:
        reader = make_reader(handle)
        try:
            summary = reader.get_summary()
        except Exception:  # noqa: BLE001 - no footer: not closed cleanly, scan instead
            summary = None
        if summary is not None:
            return {c.topic: (summary.schemas[c.schema_id].name,
                              c.metadata.get('offered_qos_profiles', ''))
                    for c in summary.channels.values()}
    out: dict[str, tuple[str, str]] = {}
    for topic, type_name, qos, *_ in _messages(mcap_path, None):
        out.setdefault(topic, (type_name, qos))
    return out


def _messages(mcap_path: Path, topics: set[str] | None):
    """(topic, type, qos yaml, log_time, data) in file order, up to the last complete chunk."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    schemas: dict[int, str] = {}
    channels: dict[int, Channel] = {}
    with open(mcap_path, 'rb') as handle:
        records = StreamReader(handle).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                return
            except (McapError, EOFError) as err:
                print(f'replay: {mcap_path} ends early ({type(err).__name__}): not closed '
                      'cleanly; replaying what was complete', file=sys.stderr)
                return
            if isinstance(rec, Schema):
                schemas[rec.id] = rec.name
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels[rec.channel_id]
                if topics is None or ch.topic in topics:
                    yield (ch.topic, schemas.get(ch.schema_id, ''),
                           ch.metadata.get('offered_qos_profiles', ''), rec.log_time, rec.data)


def replay(bag: Path, *, rate: float = 1.0, topics: list[str] | None = None,
           clock_hz: float = 0.0, wait_subscribers: int = 0, wait_timeout_s: float = 30.0,
           args: list[str] | None = None) -> int:
    """Republish ``bag``; return the number of messages sent."""
    mcap_path = find_mcap(bag)
    channels = _channels(mcap_path)
    chosen = set(topics) if topics else set(channels)
    if clock_hz > 0:
        chosen.discard('/clock')
    unknown = sorted(chosen - set(channels))
    if unknown:
        raise BagError(f'{mcap_path}: no topic(s) {unknown} in the bag; it has '
                       f'{sorted(channels)}')
    rclpy.init(args=args)
    node = rclpy.create_node('replay')
    log = node.get_logger()
    pubs = {t: node.create_publisher(message_class(channels[t][0]), t,
                                     offered_profile(channels[t][1])) for t in sorted(chosen)}
    clock_pub = node.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
    sent = 0
    try:
        if wait_subscribers > 0:
            end = time.monotonic() + wait_timeout_s
            while any(p.get_subscription_count() < wait_subscribers for p in pubs.values()):
                if time.monotonic() > end:
                    waiting = [t for t, p in pubs.items()
                               if p.get_subscription_count() < wait_subscribers]
                    log.error(f'no {wait_subscribers} subscriber(s) on {waiting} within '
                              f'{wait_timeout_s} s')
                    return sent
                time.sleep(0.05)
            time.sleep(0.5)  # let reliable / transient-local matching settle both ways
        log.info(f'replaying {sorted(chosen)} from {mcap_path} at rate {rate:g}')
        wall0 = time.monotonic()
        log0 = None
        next_clock = 0
        for topic, _, _, log_time, data in _messages(mcap_path, chosen):
            if log0 is None:
                log0 = log_time
            if rate > 0:
                delay = wall0 + (log_time - log0) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            if clock_pub is not None and log_time >= next_clock:
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(int(log_time), 1_000_000_000)
                clock_pub.publish(msg)
                next_clock = log_time + int(1e9 / clock_hz)
            pubs[topic].publish(data)
            sent += 1
        for pub in pubs.values():  # let reliable subscribers get the tail
            pub.wait_for_all_acked(Duration(seconds=5.0))
        log.info(f'replayed {sent} messages in {time.monotonic() - wall0:.2f} s')
    except KeyboardInterrupt:
        log.info(f'interrupted after {sent} messages')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return sent


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='replay', description=__doc__.split('\n\n')[0])
    p.add_argument('bag', type=Path, help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=1.0,
                   help='playback speed factor (0: as fast as possible)')
    p.add_argument('--topics', nargs='+', help='topics to replay (default: all)')
    p.add_argument('--clock', type=float, default=0.0, metavar='HZ',
                   help='publish /clock with the playback time at HZ')
    p.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                   help='start when every replayed topic has N subscribers')
    p.add_argument('--wait-timeout-s', type=float, default=30.0)
    return p


def main(args: list[str] | None = None) -> int:
    """Entry point ``replay``; exit code 2 on a bad bag or topic."""
    argv = list(sys.argv[1:] if args is None else args)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    opts = _parser().parse_args(argv)
    if opts.rate < 0:
        print(f'replay: error: --rate must be >= 0; found {opts.rate}', file=sys.stderr)
        return 2
    try:
        replay(opts.bag, rate=opts.rate, topics=opts.topics, clock_hz=opts.clock,
               wait_subscribers=opts.wait_subscribers, wait_timeout_s=opts.wait_timeout_s,
               args=['replay'] + ros_args)
    except BagError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
