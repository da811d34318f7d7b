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
Replay a bag: republish its recorded (serialized) messages, timed or in lock-step with a consumer.

``replay BAG [--rate R] [--topics T ...] [--clock HZ] [--lockstep TOPIC] ...`` (``--help``): the
recorded bytes go out unchanged, with the QoS the original publishers offered. Timed: in log-time
order, spaced as recorded / ``--rate``, waiting for every subscriber's acknowledgement after each
``--ack-every`` messages of a topic. Lock-step: sample k+1 (the messages stamped t_{k+1}) goes out
once the consumer's answer on TOPIC stamped t_k is in. Exit codes: 0 replayed (also after
Ctrl-C); 2 bad input (option, bag, topic); 3 no subscriber / no lock-step consumer within
``--wait-timeout-s``; 4 lock-step: no answer within ``--lockstep-timeout-s``.
Details and the main use (a changed law re-run on a recording): docs/recording-and-analysis.md.
Over 400 lines: the player (the ROS side), ``replay()`` and the command line are one executable.
"""
from __future__ import annotations

import argparse
from collections import deque
from dataclasses import dataclass, field
import math
from pathlib import Path
import signal
import sys
import time

from cg_common.cdr_vector import read_stamp
from cg_common.interfaces import ADMITTED_TOPICS, GRAPH_LEASE_S
from cg_common.ros_node import graph_dds_defaults
from cg_common.ros_qos import qos_profile
from cg_recording.bag_reader import BagError
from cg_recording.fastdds_profile import fast_acknowledgements
from cg_recording.recorder_node import message_class
from cg_recording.replay_bag import load_bag, Replay, samples_by_stamp
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
import yaml

__all__ = ['EXIT_BAD_INPUT', 'EXIT_NO_ANSWER', 'EXIT_NO_SUBSCRIBER', 'Replay', 'ReplayResult',
           'load_bag', 'main', 'offered_profile', 'replay']

EXIT_BAD_INPUT = 2
EXIT_NO_SUBSCRIBER = 3
EXIT_NO_ANSWER = 4
#: Depth of the graph's subscriptions (cg_common.interfaces.QOS); --ack-every must stay below it.
SUBSCRIBER_DEPTH = 1000
DEFAULT_ACK_EVERY = 100
#: Longest wait for one acknowledgement round before the replay warns and goes on (s).
ACK_TIMEOUT_S = 5.0


class ReplayError(RuntimeError):
    """A replay that cannot go on: the one line to print and the exit code."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class ReplayResult:
    """What a replay sent: messages per topic, wall time (s), lock-step facts, exit code."""

    sent: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    code: int = 0
    error: str = ''
    interrupted: bool = False
    answered: int = 0
    unanswered: int = 0

    @property
    def total(self) -> int:
        """Return the number of messages sent."""
        return sum(self.sent.values())

    def summary(self) -> str:
        """One line: messages sent per topic, wall time and the lock-step counts."""
        per_topic = ', '.join(f'{t} {n}' for t, n in self.sent.items())
        text = f'replay: sent {self.total} messages in {self.seconds:.2f} s'
        text += f': {per_topic}' if per_topic else ''
        if self.answered or self.unanswered:
            text += (f'; lock-step: {self.answered} samples answered, {self.unanswered} '
                     'incomplete samples sent without waiting')
        return text + (' (interrupted)' if self.interrupted else '')


def offered_profile(qos_yaml: str, lease_s: float | None = None) -> QoSProfile:
    """
    Return the publisher QoS for a channel's ``offered_qos_profiles`` (and liveliness lease).

    The first offer is used (reliable, volatile when the bag holds none). Discovery does not
    report the publisher's history depth (bags hold 0), so the replay keeps 1000 samples.
    """
    try:
        offers = yaml.safe_load(qos_yaml) if qos_yaml else None
    except yaml.YAMLError:
        offers = None
    first = offers[0] if isinstance(offers, list) and offers and isinstance(offers[0], dict) \
        else {}
    depth = first.get('depth')
    depth = depth if type(depth) is int and depth > 0 else SUBSCRIBER_DEPTH  # not a bool
    # What the bag says may not be offerable as is ('unknown', 'system_default', a number in
    # an older bag): only best effort and transient local are taken over from it.
    rel = 'best_effort' if first.get('reliability') == 'best_effort' else 'reliable'
    dur = 'transient_local' if first.get('durability') == 'transient_local' else 'volatile'
    return qos_profile(rel, dur, depth, lease_s=lease_s)


class _Stop:
    """SIGINT / SIGTERM set this flag; the replay loops check it between messages."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, _frame: object) -> None:
        self.signum = signum

    def __bool__(self) -> bool:
        return self.signum is not None


class _Player:
    """The ROS side of a replay: one publisher per topic, pacing, lock-step answers."""

    def __init__(self, content: Replay, *, clock_hz: float, ack_every: int, stop: _Stop,
                 result: ReplayResult) -> None:
        self.node = rclpy.create_node('replay')
        self.content = content
        self.pubs = {t: self.node.create_publisher(message_class(content.types[t]), t,
                                                   offered_profile(content.qos[t], lease_s=(
                                                       GRAPH_LEASE_S if t in ADMITTED_TOPICS
                                                       else None)))
                     for t in content.types}
        self.clock_pub = (self.node.create_publisher(Clock, '/clock', 10) if clock_hz > 0
                          else None)
        self.clock_step_ns = int(1e9 / clock_hz) if clock_hz > 0 else 0
        self.next_clock = 0
        self.ack_every = ack_every
        self.pending = {t: 0 for t in self.pubs}
        self.ack_warned: set[str] = set()
        self.stop = stop
        self.result = result
        result.sent = {t: 0 for t in self.pubs}
        self.answers: set[int] = set()
        self.answer_sub = None
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    # ---- waiting for the consumers ------------------------------------------------------
    def wait_for_subscribers(self, count: int, timeout_s: float) -> None:
        """Wait until every publisher has ``count`` subscribers; ReplayError (exit 3) if not."""
        end = time.monotonic() + timeout_s
        while True:
            waiting = [t for t, p in self.pubs.items() if p.get_subscription_count() < count]
            if not waiting:
                return
            if time.monotonic() >= end or self.stop:
                if self.stop:
                    return
                raise ReplayError(f'no {count} subscriber(s) on {waiting} within '
                                  f'{timeout_s:g} s (--wait-subscribers {count})',
                                  EXIT_NO_SUBSCRIBER)
            time.sleep(0.05)

    def subscribe_answers(self, topic: str, timeout_s: float) -> None:
        """Subscribe to the lock-step answers once ``topic`` has a publisher (exit 3 if none)."""
        end = time.monotonic() + timeout_s
        while not self.stop:
            infos = self.node.get_publishers_info_by_topic(topic)
            if infos:
                break
            if time.monotonic() >= end:
                raise ReplayError(f'--lockstep {topic}: no publisher of {topic} within '
                                  f'{timeout_s:g} s (is the consumer running?)',
                                  EXIT_NO_SUBSCRIBER)
            time.sleep(0.05)
        else:
            return
        best_effort = all(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
                          for i in infos)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIBER_DEPTH,
                         reliability=(ReliabilityPolicy.BEST_EFFORT if best_effort
                                      else ReliabilityPolicy.RELIABLE),
                         durability=DurabilityPolicy.VOLATILE)
        type_name = infos[0].topic_type
        self.answer_sub = self.node.create_subscription(
            message_class(type_name), topic, self._on_answer, qos, raw=True)
        while self.answer_sub.get_publisher_count() < 1 and not self.stop:
            if time.monotonic() >= end:
                raise ReplayError(f'--lockstep {topic}: cannot subscribe to the publisher of '
                                  f'{topic} ({type_name}) within {timeout_s:g} s',
                                  EXIT_NO_SUBSCRIBER)
            time.sleep(0.05)

    def _on_answer(self, data: bytes) -> None:
        stamp = read_stamp(data)
        if stamp is not None:
            self.answers.add(stamp)

    # ---- publishing ---------------------------------------------------------------------
    def _clock(self, t_ns: int) -> None:
        if self.clock_pub is not None and t_ns >= self.next_clock:
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
            self.clock_pub.publish(msg)
            self.next_clock = t_ns + self.clock_step_ns

    def _publish(self, topic: str, data: bytes) -> None:
        self.pubs[topic].publish(data)
        self.result.sent[topic] += 1
        if self.ack_every:
            self.pending[topic] += 1
            if self.pending[topic] >= self.ack_every:
                self._acknowledged(topic)

    def _acknowledged(self, topic: str) -> None:
        """Wait until every subscriber of ``topic`` acknowledged what was sent (flow control)."""
        self.pending[topic] = 0
        if not self.pubs[topic].wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S)) \
                and topic not in self.ack_warned:
            self.ack_warned.add(topic)
            print(f'replay: warning: a subscriber of {topic} did not acknowledge within '
                  f'{ACK_TIMEOUT_S:g} s; going on', file=sys.stderr)

    def _pace(self, wall0: float, dt_ns: int, rate: float) -> None:
        delay = wall0 + dt_ns * 1e-9 / rate - time.monotonic()
        while delay > 0 and not self.stop:
            time.sleep(min(delay, 0.1))
            delay = wall0 + dt_ns * 1e-9 / rate - time.monotonic()

    def play_timed(self, rate: float) -> None:
        """Publish in log-time order, spaced as recorded / ``rate`` (0: no spacing)."""
        messages = self.content.messages
        wall0 = time.monotonic()
        log0 = messages[0][1] if messages else 0
        for topic, log_time, data in messages:
            if self.stop:
                return
            if rate > 0:
                self._pace(wall0, log_time - log0, rate)
            self._clock(log_time)
            self._publish(topic, data)

    def play_lockstep(self, topic: str, rate: float, timeout_s: float, ahead: int = 1) -> None:
        """
        Publish sample k+1 once the answer on ``topic`` stamped t_k is in (see module doc).

        ``ahead`` > 1: up to that many complete samples may wait for their answers (the consumer's
        queue never holds more); 1 is strict lock-step.
        """
        samples = samples_by_stamp(self.content.messages)
        selected = set(self.pubs)
        waiting: deque[tuple[int, int]] = deque()  # (stamp, sample index) sent, not answered
        wall0 = time.monotonic()
        t0 = samples[0][0] if samples else 0
        for k, (t_ns, msgs) in enumerate(samples):
            while len(waiting) >= ahead:
                if not self._answer(topic, *waiting[0], len(samples), timeout_s):
                    return
                waiting.popleft()
            if self.stop:
                return
            if rate > 0:
                self._pace(wall0, t_ns - t0, rate)
            self._clock(t_ns)
            for name, data in msgs:
                self.pubs[name].publish(data)
                self.result.sent[name] += 1
            if {name for name, _ in msgs} == selected:
                waiting.append((t_ns, k))
            else:
                self.result.unanswered += 1
        while waiting:
            if not self._answer(topic, *waiting[0], len(samples), timeout_s):
                return
            waiting.popleft()

    def _answer(self, topic: str, t_ns: int, k: int, n: int, timeout_s: float) -> bool:
        """Wait for the answer stamped ``t_ns``; False if stopped, ReplayError (exit 4) if late."""
        end = time.monotonic() + timeout_s
        while t_ns not in self.answers:
            if self.stop:
                return False
            left = end - time.monotonic()
            if left <= 0:
                raise ReplayError(
                    f'--lockstep {topic}: no answer stamped {t_ns * 1e-9:.9g} s (sample {k + 1} '
                    f'of {n}) within {timeout_s:g} s; is the consumer fresh and subscribed to '
                    'every replayed topic?', EXIT_NO_ANSWER)
            self.executor.spin_once(timeout_sec=min(left, 0.1))
        self.answers.discard(t_ns)
        self.result.answered += 1
        return True

    def finish(self) -> None:
        """Let reliable subscribers get the tail (acknowledged within ACK_TIMEOUT_S)."""
        for topic, pub in self.pubs.items():
            if self.result.sent.get(topic) and not pub.wait_for_all_acked(
                    Duration(seconds=ACK_TIMEOUT_S)) and topic not in self.ack_warned:
                print(f'replay: warning: the last messages on {topic} were not acknowledged '
                      f'by every subscriber within {ACK_TIMEOUT_S:g} s', file=sys.stderr)

    def destroy(self) -> None:
        """Destroy the executor and the node."""
        self.executor.shutdown(timeout_sec=0.0)
        self.node.destroy_node()


def replay(bag: Path, *, rate: float | None = None, topics: list[str] | None = None,
           clock_hz: float = 0.0, wait_subscribers: int = 0, wait_timeout_s: float = 30.0,
           ack_every: int = DEFAULT_ACK_EVERY, lockstep: str | None = None,
           lockstep_timeout_s: float = 10.0, ahead: int = 1,
           args: list[str] | None = None) -> ReplayResult:
    """
    Republish ``bag`` (see module docstring); return what was sent and the exit code.

    ``rate`` None: 1.0 when timed, no time pacing in lock-step. Raises ``BagError`` for a bad bag
    or topic before anything is published. Best called in a process of its own (the ``replay``
    executable): Fast DDS reads its profile file once per process, so in a process that already
    used rclpy the 2 ms heartbeat is not applied and each acknowledgement round can take ~3 s.
    """
    content = load_bag(bag, topics, drop_clock=clock_hz > 0, stamped=lockstep is not None)
    for notice in content.notices:
        print(f'replay: notice: {notice}', file=sys.stderr)
    result = ReplayResult()
    stop = _Stop()
    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    player = None
    wall0 = time.monotonic()
    try:
        with fast_acknowledgements():
            graph_dds_defaults()
            try:
                rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
            except Exception as err:  # noqa: BLE001 - rcl's error for bad --ros-args
                raise ReplayError(f'cannot start ROS ({type(err).__name__}: '
                                  f'{str(err).splitlines()[0] if str(err) else err!r})',
                                  EXIT_BAD_INPUT) from err
            player = _Player(content, clock_hz=clock_hz, ack_every=0 if lockstep else ack_every,
                             stop=stop, result=result)
        if lockstep:
            player.subscribe_answers(lockstep, wait_timeout_s)
        needed = max(wait_subscribers, 1 if lockstep else 0)
        if needed:
            player.wait_for_subscribers(needed, wait_timeout_s)
            time.sleep(0.5)  # let reliable matching settle both ways
        if not lockstep and rate == 0 and not stop:
            paced = (f'paced by acknowledgements (every {ack_every} messages of a topic)'
                     if ack_every else 'not paced at all (--ack-every 0)')
            print(f'replay: notice: --rate 0 is {paced}, not by processing: a subscriber slower '
                  'than that drops samples from its own queue; --lockstep TOPIC paces on a '
                  "consumer's answers", file=sys.stderr)
        wall0 = time.monotonic()
        if lockstep:
            player.play_lockstep(lockstep, rate or 0.0, lockstep_timeout_s, ahead)
        else:
            player.play_timed(1.0 if rate is None else rate)
        if not stop:
            player.finish()
    except ReplayError as err:
        result.code, result.error = err.code, str(err)
    finally:
        result.seconds = time.monotonic() - wall0
        result.interrupted = bool(stop)
        if player is not None:
            player.destroy()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return result


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (``replay: error: ...``), exit code 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog='replay', description=__doc__.split('\n\n')[0])
    p.add_argument('bag', type=Path, help='bag directory or .mcap file')
    p.add_argument('--rate', type=float, default=None,
                   help='playback speed factor (0: as fast as possible; default 1, and no time '
                   'pacing with --lockstep)')
    p.add_argument('--topics', nargs='+', help='topics to replay (default: all)')
    p.add_argument('--clock', type=float, default=0.0, metavar='HZ',
                   help='publish /clock with the playback time at HZ')
    p.add_argument('--wait-subscribers', type=int, default=0, metavar='N',
                   help='start when every replayed topic has N subscribers')
    p.add_argument('--wait-timeout-s', type=float, default=30.0, metavar='S',
                   help='give up waiting for subscribers after S s (exit 3)')
    p.add_argument('--ack-every', type=int, default=DEFAULT_ACK_EVERY, metavar='N',
                   help='wait for every subscriber to acknowledge after every N messages of a '
                   f'topic (1-{SUBSCRIBER_DEPTH - 1}; 0: no flow control)')
    p.add_argument('--lockstep', metavar='TOPIC',
                   help="publish sample k+1 once TOPIC carries the consumer's answer stamped t_k")
    p.add_argument('--lockstep-timeout-s', type=float, default=10.0, metavar='S',
                   help='lock-step: a missing answer after S s is an error (exit 4)')
    p.add_argument('--ahead', type=int, default=1, metavar='N',
                   help='lock-step: up to N samples sent before their answers are in (1: strict '
                   f"lock-step; up to {SUBSCRIBER_DEPTH - 1}, below the consumer's queue depth)")
    return p


def _check(opts: argparse.Namespace) -> str | None:
    """Return the problem with the options, or None."""
    finite = math.isfinite
    if opts.rate is not None and not (finite(opts.rate) and opts.rate >= 0):
        return f'--rate must be a finite number >= 0 (0: as fast as possible); found {opts.rate}'
    if not (finite(opts.clock) and opts.clock >= 0):
        return f'--clock must be a finite rate >= 0 Hz (0: no /clock); found {opts.clock}'
    if opts.wait_subscribers < 0:
        return f'--wait-subscribers must be >= 0; found {opts.wait_subscribers}'
    if not (finite(opts.wait_timeout_s) and opts.wait_timeout_s >= 0):
        return f'--wait-timeout-s must be a finite time >= 0 s; found {opts.wait_timeout_s}'
    if not 0 <= opts.ack_every < SUBSCRIBER_DEPTH:
        return (f'--ack-every must be 0 (off) or 1-{SUBSCRIBER_DEPTH - 1}, below the '
                f"subscribers' queue depth; found {opts.ack_every}")
    if not (finite(opts.lockstep_timeout_s) and opts.lockstep_timeout_s > 0):
        return ('--lockstep-timeout-s must be a finite time > 0 s; found '
                f'{opts.lockstep_timeout_s}')
    if not 1 <= opts.ahead < SUBSCRIBER_DEPTH:
        return f'--ahead must be 1-{SUBSCRIBER_DEPTH - 1}; found {opts.ahead}'
    if opts.ahead > 1 and not opts.lockstep:
        return '--ahead applies to lock-step only; give --lockstep TOPIC'
    if opts.lockstep is not None and not opts.lockstep.startswith('/'):
        return ('--lockstep needs an absolute topic name such as /mrac/output; found '
                f'{opts.lockstep!r}')
    if opts.lockstep and opts.topics and opts.lockstep in opts.topics:
        return (f'--lockstep {opts.lockstep} is also a replayed topic; it must be the '
                "consumer's output")
    return None


def main(args: list[str] | None = None) -> int:
    """Entry point ``replay``; exit codes in the module docstring."""
    argv = list(sys.argv[1:] if args is None else args)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    opts = _parser().parse_args(argv)
    problem = _check(opts)
    if problem:
        print(f'replay: error: {problem}', file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        result = replay(opts.bag, rate=opts.rate, topics=opts.topics, clock_hz=opts.clock,
                        wait_subscribers=opts.wait_subscribers,
                        wait_timeout_s=opts.wait_timeout_s, ack_every=opts.ack_every,
                        lockstep=opts.lockstep, lockstep_timeout_s=opts.lockstep_timeout_s,
                        ahead=opts.ahead, args=['replay'] + ros_args)
    except BagError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    if result.error:
        print(f'replay: error: {result.error}', file=sys.stderr)
    print(result.summary(), flush=True)
    return result.code


if __name__ == '__main__':
    sys.exit(main())
