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

"""The ROS side of a replay: a publisher per topic, pacing, acknowledgements, lock-step answers."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
import sys
import time

from cg_common.cdr_vector import read_stamp
from cg_common.exit_codes import EXIT_REPLAY_NO_ANSWER, EXIT_REPLAY_NO_SUBSCRIBER
from cg_common.interfaces import ADMITTED_TOPICS, GRAPH_LEASE_S
from cg_common.ros_qos import qos_profile
from cg_recording.recorder_node import message_class
from cg_recording.replay_bag import Replay, samples_by_stamp
import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
import yaml

__all__ = ['ACK_TIMEOUT_S', 'offered_profile', 'Player', 'ReplayError', 'ReplayResult', 'StopFlag',
           'SUBSCRIBER_DEPTH']

#: Depth of the graph's subscriptions (cg_common.interfaces.QOS); --ack-every must stay below it.
SUBSCRIBER_DEPTH = 1000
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


class StopFlag:
    """SIGINT / SIGTERM set this flag; the replay loops check it between messages."""

    def __init__(self) -> None:
        self.signum: int | None = None

    def __call__(self, signum: int, _frame: object) -> None:
        self.signum = signum

    def __bool__(self) -> bool:
        return self.signum is not None


class Player:
    """The ROS side of a replay: one publisher per topic, pacing, lock-step answers."""

    def __init__(self, content: Replay, *, clock_hz: float, ack_every: int, stop: StopFlag,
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
                                  EXIT_REPLAY_NO_SUBSCRIBER)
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
                                  EXIT_REPLAY_NO_SUBSCRIBER)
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
                                  EXIT_REPLAY_NO_SUBSCRIBER)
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
        Publish sample k+1 once the answer on ``topic`` stamped t_k is in (``replay_node``).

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
                    'every replayed topic?', EXIT_REPLAY_NO_ANSWER)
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
