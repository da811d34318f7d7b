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
Recorder node: raw (serialized) subscriptions written to a rosbag2-compatible MCAP bag.

Parameters: ``cg_recording.recorder_settings.RecorderSettings``. A message is logged at its
receive time (with use_sim_time: simulation time, the newest /clock taken) and published at its
header stamp. Subscriptions request the QoS the publishers offer, as rosbag2 does. Once every
subscription exists a ``recorder`` status ``ready`` goes out on /diagnostics, with the publishers
each has matched (the plant's start handshake); the nodes' parameters are recorded by
``cg_recording.parameter_snapshots``. Exit codes: 0 stopped by SIGINT / SIGTERM, 2 bad parameters
(``EXIT_BAD_PARAMETERS``), 6 disk full (``EXIT_DISK_FULL``), 7 another write error
(``EXIT_WRITE_ERROR``). Details: docs/recording-and-analysis.md, "Recording".
Over 400 lines: subscriptions, QoS following, sim-time log times and closing share one writer.
"""
from __future__ import annotations

import importlib
import time

from cg_common.cdr_parameter_event import parameter_event_cdr
from cg_common.cdr_vector import read_stamp
from cg_common.errors import ParameterError, StartError
from cg_common.exit_codes import EXIT_BAD_PARAMETERS, EXIT_DISK_FULL, EXIT_WRITE_ERROR
from cg_common.interfaces import FIELDS, MATCHED_KEY, NODE_NAMES, QOS, TOPICS
from cg_common.ros_node import run, RunHooks, SPIN_TIMEOUT_S
from cg_common.ros_params import SettingsParameters
from cg_common.ros_qos import policy
from cg_recording.bag_writer import BagDiskFullError, BagWriter, BagWriterError, OfferedQos
from cg_recording.parameter_snapshots import ParameterSnapshots
from cg_recording.recorder_settings import EXTRA_TOPICS, RecorderSettings
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription

__all__ = ['EXIT_BAD_PARAMETERS', 'EXIT_DISK_FULL', 'EXIT_WRITE_ERROR', 'EXTRA_TOPICS',
           'MAX_STAMP_JUMP_NS', 'Recorder', 'SIM_STAMPED', 'default_topics', 'main',
           'message_class', 'take_serialized']


#: Sleep between polls when nothing was queued (s): messages gather for the next batch (the
#: rates it was chosen for: docs/benchmarks.md, "Recorder").
IDLE_SLEEP_S = 0.002
#: Timers, services and the sim-time clock are served at least this often (s); their periods
#: are 0.5 s and more, and the logged times do not depend on it (see ``_write``).
SERVE_PERIOD_S = 0.02

#: Topics whose stamps are simulation time t_k in the graph.
SIM_STAMPED = frozenset(FIELDS) | {'/clock'}
#: use_sim_time: a graph sample stamped ahead of the newest /clock is logged at its stamp if that
#: is at most this far (ns of simulated time) after its topic's previous logged stamp (or the
#: clock); else at the clock.
MAX_STAMP_JUMP_NS = 1_000_000_000


def default_topics() -> dict[str, str]:
    """Topic -> type recorded when the ``topics`` parameter is empty."""
    out = {name: type_ for name, (type_, _) in TOPICS.items()}
    out.update(EXTRA_TOPICS)
    return out


def message_class(type_name: str) -> type:
    """Return the Python class of ``pkg/msg/Type`` (no rosidl_runtime_py on the pip path)."""
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f'invalid message type {type_name!r}; expected pkg/msg/Type')
    module = importlib.import_module(f'{parts[0]}.{parts[1]}')
    try:
        return getattr(module, parts[2])
    except AttributeError as err:
        raise ValueError(f'no message type {parts[2]!r} in {module.__name__}') from err


def take_serialized(sub: Subscription, limit: int) -> list[bytes] | None:
    """
    Take up to ``limit`` messages queued on the raw subscription ``sub``; None: cannot here.

    Why not the executor: it wakes once per message (wait set, ready check, callback dispatch);
    taking in a loop while messages are queued is faster (docs/benchmarks.md, "Recorder":
    ``bench/bench_recorder.py --compare-take`` measures both). rclpy
    (Jazzy) has no public call that takes a message outside the executor, so this makes the
    call the executor itself makes (``Executor._take_subscription``): the C binding
    ``sub.handle.take_message(msg_type, raw)``, under ``with sub.handle`` as rclpy holds it. It
    is the one place the recorder uses it. If this rclpy's handle has no such method, None: the
    caller then lets the executor deliver every message to the subscription's callback (the
    public API; ``RecorderSettings.batch_take`` false does the same).
    """
    take = getattr(sub.handle, 'take_message', None)
    if take is None:
        return None
    out = []
    with sub.handle:
        while len(out) < limit:
            taken = take(sub.msg_type, True)
            if taken is None:
                break
            out.append(taken[0])
    return out


def _offered(profile) -> OfferedQos:
    def name(policy) -> str:
        return policy.name.lower()
    return OfferedQos(history=name(profile.history), depth=int(profile.depth),
                      reliability=name(profile.reliability),
                      durability=name(profile.durability),
                      deadline_ns=int(profile.deadline.nanoseconds),
                      lifespan_ns=int(profile.lifespan.nanoseconds),
                      liveliness=name(profile.liveliness),
                      liveliness_lease_duration_ns=int(
                          profile.liveliness_lease_duration.nanoseconds),
                      avoid_ros_namespace_conventions=bool(
                          profile.avoid_ros_namespace_conventions))


class Recorder(Node, RunHooks):
    """Subscribes raw to the selected topics and appends every message to a ``BagWriter``."""

    #: Messages taken per callback at most (then the executor serves the other topics).
    _BATCH = 200
    #: Messages taken per topic and round in ``poll``.
    _ROUND = 10

    def __init__(self) -> None:
        super().__init__(NODE_NAMES['recorder'])
        self.params = SettingsParameters(self, RecorderSettings(), self._on_change)
        settings = self.params.settings
        if not settings.output_dir:
            raise ParameterError('output_dir is required: the bag directory to create '
                                 '(--ros-args -p output_dir:=/path/to/bag)')
        self._depth = settings.queue_depth
        #: Messages are taken in batches (``take_serialized``); False: the executor delivers.
        self._batch = settings.batch_take
        self._wanted = self._select(list(settings.topics))
        self._writer = self._open_bag(settings)
        #: Set when the recording stopped by itself (a write error): ends ``run``'s loop.
        self.exit_code: int | None = None
        self._served = 0.0  # when the idle loop last let the executor serve timers
        self._subs: dict[str, Subscription] = {}
        self._last_matched: dict[str, int] = {}
        self._clock = self.get_clock()
        self._busy_s = 0.0
        self._received = 0  # messages the executor delivered (the rest are taken by poll)
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_now = 0
        # use_sim_time: messages received before the first /clock, logged at its time
        self._awaiting_clock = self._sim_time and '/clock' in self._wanted
        self._held: list[tuple[str, bytes, int | None]] = []
        self._last_stamp: dict[str, int] = {}  # per graph topic: the newest stamp logged as such
        #: The write error that stopped the recording (BagDiskFullError when the disk is full).
        self.stop_reason: BagWriterError | None = None
        self._requested: dict[str, tuple[ReliabilityPolicy, DurabilityPolicy]] = {}
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._subscribe_known()
        self._snapshots = (ParameterSnapshots(self, self._write_snapshot)
                           if '/parameter_events' in self._wanted else None)
        # Wall-clock (steady) timers: with use_sim_time the node clock stands still until the
        # first /clock, and 'ready' must go out before the graph starts it.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.5, self._discover, clock=steady)
        self._flush_timer = self.create_timer(settings.flush_period_s, self._flush, clock=steady)
        self._status_timer = self.create_timer(settings.status_period_s, self._publish_status,
                                               clock=steady)
        self.get_logger().info(
            f'recording {len(self._wanted)} topics to {self._writer.path} '
            f'(compression {settings.compression}, chunks of {settings.chunk_size_kib} KiB, '
            f'flushed every {settings.flush_period_s:g} s'
            f'{"" if self._batch else ", every message through the executor"})')
        self._publish_status()

    def _open_bag(self, settings: RecorderSettings) -> BagWriter:
        """Create the bag directory; a StartError (no space) or ParameterError if it cannot."""
        try:
            return BagWriter(settings.output_dir, chunk_size=settings.chunk_size_kib * 1024,
                             compression=settings.compression,
                             custom_data={'recorder_topics': ','.join(self._wanted)})
        # BagWriter turns every OSError of its start into one of these (it removes what it
        # made); compression and chunk size are checked by the settings before.
        except BagDiskFullError as err:
            raise StartError(f'recorder: {err}', EXIT_DISK_FULL) from err
        except BagWriterError as err:  # the directory exists or cannot be made
            raise ParameterError(f'output_dir: {err}') from err

    def _on_change(self, settings: RecorderSettings, changed: frozenset) -> None:
        """Apply a live change of the flush or status period (the others are read-only)."""
        if 'flush_period_s' in changed:
            self._flush_timer.timer_period_ns = round(settings.flush_period_s * 1e9)
        if 'status_period_s' in changed:
            self._status_timer.timer_period_ns = round(settings.status_period_s * 1e9)
        self.get_logger().info(f'flush every {settings.flush_period_s:g} s, status every '
                               f'{settings.status_period_s:g} s')

    # -- topic selection and subscriptions ----------------------------------------------------
    @staticmethod
    def _select(topics: list[str]) -> dict[str, str | None]:
        known = default_topics()
        chosen = [t if t.startswith('/') else '/' + t for t in topics if t]
        if not chosen:
            return dict(known)
        return {t: known.get(t) for t in chosen}

    def _request(self, topic: str) -> tuple[ReliabilityPolicy, DurabilityPolicy]:
        """
        Return the (reliability, durability) to request on ``topic``.

        With publishers present: rosbag2's adapt_request_to_offers (reliable / transient local
        only if every publisher offers it). Before any publisher exists: what the graph's
        publishers will offer (``cg_common.interfaces.QOS``), so a transient-local request
        gets the samples published before discovery matched the recorder; else reliable,
        volatile.
        """
        infos = self.get_publishers_info_by_topic(topic)
        if not infos:
            rel, dur, _ = QOS.get(topic, ('reliable', 'volatile', 0))
            return policy(ReliabilityPolicy, rel), policy(DurabilityPolicy, dur)
        rel = [i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos]
        dur = [i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos]
        if any(rel) and not all(rel):
            self.get_logger().warning(f'some, not all, publishers on {topic} are reliable: '
                                      'subscribing best effort (messages may be dropped)')
        return (ReliabilityPolicy.RELIABLE if all(rel) else ReliabilityPolicy.BEST_EFFORT,
                DurabilityPolicy.TRANSIENT_LOCAL if all(dur) else DurabilityPolicy.VOLATILE)

    def _incompatible(self, topic: str) -> bool:
        """Return True if a publisher's offer cannot match what ``topic`` requested."""
        rel, dur = self._requested[topic]
        for info in self.get_publishers_info_by_topic(topic):
            offer = info.qos_profile
            if rel == ReliabilityPolicy.RELIABLE and \
                    offer.reliability == ReliabilityPolicy.BEST_EFFORT:
                return True
            if dur == DurabilityPolicy.TRANSIENT_LOCAL and \
                    offer.durability == DurabilityPolicy.VOLATILE:
                return True
        return False

    def _subscribe(self, topic: str, type_name: str) -> None:
        reliability, durability = self._request(topic)
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self._depth,
                         reliability=reliability, durability=durability)
        old = self._subs.pop(topic, None)
        if old is not None:
            self.destroy_subscription(old)
        self._wanted[topic] = type_name
        self._requested[topic] = (reliability, durability)
        self._subs[topic] = self.create_subscription(
            message_class(type_name), topic, lambda data, t=topic: self._on_message(t, data), qos,
            raw=True)
        self.get_logger().info(f'subscribed {topic} [{type_name}] {reliability.name.lower()}, '
                               f'{durability.name.lower()}')

    def _subscribe_known(self) -> None:
        for topic, type_name in self._wanted.items():
            if type_name is not None and topic not in self._subs:
                self._subscribe(topic, type_name)

    def _discover(self) -> None:
        """Resolve the types of user-selected topics; follow changes in the publishers' QoS."""
        pending = [t for t, ty in self._wanted.items() if ty is None]
        if pending:
            types = dict(self.get_topic_names_and_types())
            for topic in pending:
                if types.get(topic):
                    self._subscribe(topic, types[topic][0])
            if all(self._wanted.values()):
                self._publish_status()
        for topic in list(self._subs):
            # An offer the request cannot match (best effort vs reliable, volatile vs transient
            # local): follow the publishers, as rosbag2 does for late publishers. A compatible
            # subscription is never recreated (a transient-local one would record the
            # publisher's history twice).
            if self._incompatible(topic):
                self.get_logger().warning(f'a publisher of {topic} offers a QoS the '
                                          'subscription cannot match: resubscribing')
                self._subscribe(topic, self._wanted[topic])
        if self._snapshots is not None and self.stop_reason is None:
            self._snapshots.poll()
        matched = self._matched_counts()
        if matched != self._last_matched:
            self._last_matched = matched
            self._publish_status()  # at once: a plant may be waiting for these matches

    # -- messages -----------------------------------------------------------------------------
    def _on_message(self, topic: str, data: bytes) -> None:
        """Subscription callback: write this message, then what else is queued on the topic."""
        t0 = time.perf_counter()
        self._received += 1
        self._write(topic, data, self._clock.now().nanoseconds)
        self._take(topic, self._BATCH)
        self._busy_s += time.perf_counter() - t0

    def _write(self, topic: str, data: bytes, now_ns: int) -> None:
        """Write one message received at ``now_ns`` (node clock); nothing once writing failed."""
        if self.stop_reason is not None:
            return
        w = self._writer
        try:
            if not w.has_topic(topic):
                infos = self.get_publishers_info_by_topic(topic)
                hashes = [str(i.topic_type_hash) for i in infos]
                w.add_topic(topic, self._wanted[topic], [_offered(i.qos_profile) for i in infos],
                            next((h for h in hashes if h.startswith('RIHS')), None))
            stamp = read_stamp(data) if w.is_stamped(topic) else None
            if self._sim_time:
                if self._awaiting_clock:
                    if topic != '/clock':
                        self._hold(topic, data, stamp, now_ns)
                        return
                    self._clock_started(stamp)
                now_ns = self._sim_log_time(topic, stamp, now_ns)
            w.write(topic, data, now_ns, now_ns if stamp is None else stamp)
        except BagWriterError as err:  # the writer's one error type (disk full, I/O error)
            self._write_failed(err)

    def _write_snapshot(self, event: ParameterEvent) -> None:
        """Write a node's parameters (``ParameterSnapshots``) on /parameter_events, as now."""
        self._write('/parameter_events', parameter_event_cdr(event),
                    self._clock.now().nanoseconds)

    def _sim_log_time(self, topic: str, stamp: int | None, now_ns: int) -> int:
        """
        Log time (simulation time) of a message with ``stamp`` received at node time ``now_ns``.

        The node clock follows /clock through the executor, behind the messages this node takes
        directly: the newest /clock taken here is "now". A graph sample stamped ahead of it is
        logged at its stamp if the stamp continues its topic: at most ``MAX_STAMP_JUMP_NS``
        after the topic's previous logged stamp or "now" (its /clock is queued or in flight, or
        /clock was matched late); else at "now" (a bad stamp, a wall-clock stamp). The queued
        /clock is not taken from here (docs/recording-and-analysis.md, "Recording").
        """
        if topic == '/clock' and stamp is not None:
            self._sim_now = max(self._sim_now, stamp)
        now = max(now_ns, self._sim_now)
        if stamp is None or topic not in SIM_STAMPED or stamp <= now:
            return now
        if stamp <= max(now, self._last_stamp.get(topic, now)) + MAX_STAMP_JUMP_NS:
            self._last_stamp[topic] = stamp
            return stamp
        return now

    def _hold(self, topic: str, data: bytes, stamp: int | None, now_ns: int) -> None:
        """Keep a message that arrived before the first /clock (use_sim_time)."""
        self._held.append((topic, data, stamp))
        if len(self._held) >= self._depth:
            self.get_logger().warning(
                f'use_sim_time is set but no /clock arrived in {len(self._held)} messages: '
                'logging them at the node clock (is anything publishing /clock?)')
            self._awaiting_clock = False
            self._release_held(now_ns)

    def _clock_started(self, first_clock_ns: int | None) -> None:
        """First /clock: write the held messages at its time (what rosbag2 logs first)."""
        self._awaiting_clock = False
        self._sim_now = max(self._sim_now, first_clock_ns or 0)
        self._release_held(self._sim_now)

    def _release_held(self, log_ns: int) -> None:
        """Write the held messages as received at ``log_ns`` (``_sim_log_time``)."""
        held, self._held = self._held, []
        for topic, data, stamp in held:
            t = self._sim_log_time(topic, stamp, log_ns)
            self._writer.write(topic, data, t, t if stamp is None else stamp)

    def _write_failed(self, err: BagWriterError) -> None:
        """Stop recording after a failed write (the run loop ends, ``close`` finishes the bag)."""
        if err is not self._writer.failed:
            raise err
        if self.stop_reason is None:
            self.stop_reason = err
            self.exit_code = (EXIT_DISK_FULL if isinstance(err, BagDiskFullError)
                              else EXIT_WRITE_ERROR)

    def _flush(self) -> None:
        if self.stop_reason is not None or self._writer.closed:
            return
        try:
            self._writer.flush()
        except BagWriterError as err:  # finishing the chunk failed: as for a message
            self._write_failed(err)

    def _take(self, topic: str, limit: int, now_ns: int | None = None) -> int:
        """Take up to ``limit`` queued messages of ``topic`` without the executor; return count."""
        if not self._batch:
            return 0
        taken = take_serialized(self._subs[topic], limit)
        if taken is None:
            self._batch = False
            self.get_logger().warning('this rclpy cannot take messages outside the executor: '
                                      'every message goes through the executor (slower)')
            return 0
        # One clock reading per batch: the messages taken together were all in by then (the
        # reading costs about as much as writing a message).
        if now_ns is None:
            now_ns = self._clock.now().nanoseconds
        for data in taken:
            self._write(topic, data, now_ns)
        return len(taken)

    def poll(self, limit: int = 200) -> int:
        """
        Take what is queued on every subscription; return how many were written.

        The executor wakes once per message; taking in a loop while messages keep coming is
        faster (``take_serialized``).
        """
        t0 = time.perf_counter()
        # /clock first: a sample's messages follow its /clock, so their log time is not older
        # than their stamp. In rounds of a few messages per topic: when the recorder is behind,
        # taking all queued /clock first would date every queued sample at the newest /clock
        # (200 samples late, 2 s at dt = 10 ms).
        topics = sorted(self._subs, key=lambda t: t != '/clock')
        n = 0
        for _ in range(max(1, limit // self._ROUND)):
            now_ns = self._clock.now().nanoseconds
            got = sum(self._take(topic, self._ROUND, now_ns) for topic in topics)
            n += got
            if got < self._ROUND:
                break
        if n:
            self._busy_s += time.perf_counter() - t0
        return n

    def capacity(self) -> float:
        """Messages per second of time spent taking and writing (the sustainable rate)."""
        return self._writer.message_count / self._busy_s if self._busy_s > 0 else float('nan')

    # -- status -------------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """Return True once every selected topic has a subscription."""
        return all(t in self._subs for t in self._wanted)

    def _publish_status(self, message: str | None = None) -> None:
        status = DiagnosticStatus(level=DiagnosticStatus.OK, name='recorder',
                                  hardware_id=str(self._writer.path))
        if message is None:
            message = 'ready' if self.ready else 'waiting for topic types'
            if not self.ready:
                status.level = DiagnosticStatus.WARN
        status.message = message
        counts = self._writer.counts()
        status.values = [KeyValue(key='messages', value=str(self._writer.message_count)),
                         KeyValue(key='bag', value=str(self._writer.bag_dir))]
        status.values += [KeyValue(key=t, value=str(counts.get(t, 0))) for t in self._wanted]
        # The plant's start handshake: it starts once every per-step topic here has matched.
        status.values += [KeyValue(key=MATCHED_KEY + t, value=str(n))
                          for t, n in self._matched_counts().items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)

    def _matched_counts(self) -> dict[str, int]:
        """Topic -> publishers matched by its subscription (volatile: what we may miss)."""
        return {t: sub.get_publisher_count() for t, sub in self._subs.items()}

    # -- the run loop (cg_common.ros_node.RunHooks) ---------------------------------------------
    def serve(self) -> None:
        """
        One turn of ``run``'s loop: take what is queued; when nothing is, let messages gather.

        When a poll finds nothing, the executor serves the timers, services and the sim-time
        clock (``spin_once(0)``, at most every SERVE_PERIOD_S: a SingleThreadedExecutor rebuilds
        its wait set at every call, costly at every idle poll), then the loop sleeps
        IDLE_SLEEP_S so that messages gather in the reader histories (``queue_depth`` deep) and
        the next poll takes a batch instead of waking per message. Without batches
        (``batch_take`` false): the executor delivers the next message or timer.
        """
        if not self._batch:
            self.executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            return
        if self.poll() == 0:
            if time.monotonic() - self._served >= SERVE_PERIOD_S:
                self.executor.spin_once(timeout_sec=0.0)
                self._served = time.monotonic()
            time.sleep(IDLE_SLEEP_S)

    def drain(self, quiet_s: float = 0.3, limit_s: float = 3.0) -> None:
        """
        Loop ended (SIGINT / SIGTERM): take messages until none arrived for ``quiet_s``.

        At most ``limit_s`` (within the supervisor's grace, ``supervisor.STOP_GRACE_S``); not
        after a write error (nothing more is written).
        """
        end = time.monotonic() + limit_s
        quiet_since = time.monotonic()
        while time.monotonic() < end and self.stop_reason is None:
            taken = self.poll()
            if taken == 0:
                before = self._received
                self.executor.spin_once(timeout_sec=0.05)
                taken = self._received - before
            if taken:
                quiet_since = time.monotonic()
            elif time.monotonic() - quiet_since >= quiet_s:
                break

    def before_shutdown(self) -> None:
        """
        Finish the bag (``close``) and say 'closed' on /diagnostics: ``run``'s last call.

        ``exit_code`` becomes what closing says (EXIT_DISK_FULL / EXIT_WRITE_ERROR when a write
        failed or the bag could not be finished, else unchanged). No status once the context is
        gone (an external ROS shutdown): nothing can be published then.
        """
        self.exit_code = self.close() or self.exit_code
        if self.context.ok():
            self._publish_status('closed')

    def close(self) -> int:
        """
        Finalize the bag (summary, statistics, metadata.yaml), log what was written; exit code.

        0, or after a write error (``stop_reason``) ``EXIT_DISK_FULL`` / ``EXIT_WRITE_ERROR``,
        logged in one line.
        """
        w = self._writer
        if w.closed:
            return 0
        if self._snapshots is not None:
            self._snapshots.close()
        if self._held and self.stop_reason is None:  # no /clock ever came
            try:
                self._release_held(self._clock.now().nanoseconds)
            except BagWriterError as err:
                self._write_failed(err)
        try:
            bag = w.close()
        except BagWriterError as err:  # could not even finish it: left as after SIGKILL
            self.get_logger().error(str(err))
            return EXIT_DISK_FULL if isinstance(w.failed, BagDiskFullError) else EXIT_WRITE_ERROR
        code = 0
        if isinstance(self.stop_reason, BagDiskFullError):
            self.get_logger().error(
                f'no space left on {w.bag_dir} after {w.message_count} messages: recording '
                'stopped; the bag holds them and is closed')
            code = EXIT_DISK_FULL
        elif self.stop_reason is not None:
            self.get_logger().error(
                f'{self.stop_reason} after {w.message_count} messages: recording stopped; the '
                'bag holds them and is closed')
            code = EXIT_WRITE_ERROR
        counts = ', '.join(f'{t} {n}' for t, n in w.counts().items())
        self.get_logger().info(f'bag closed: {bag} ({w.message_count} messages: '
                               f'{counts or "none"}; capacity {self.capacity():.0f} msg/s)')
        return code


def main(args: list[str] | None = None) -> None:
    """Entry point ``recorder``: record until SIGINT / SIGTERM or a write error, finish the bag."""
    raise SystemExit(run(Recorder, args, executor_factory=SingleThreadedExecutor))


if __name__ == '__main__':
    main()
