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
The plant simulator node: owns simulation time, publishes /clock, /plant/state, /plant/applied.

Per step k (t_k = k * dt_ns), as in ``cg_sim.simulator``: ``PitchPlant.measure()`` gives y_k,
published on /plant/state; when u_bl and u_ad stamped t_k are in, ``PitchPlant.step(u_bl + u_ad)``
applies them (elevator limit, and the optional delay and servo, inside) and /plant/applied
reports what was applied (u: the command after the limits, before the delay and servo).

Lock-step mode advances as soon as both inputs of step k arrived (deterministic, as fast as the
graph allows). Real-time mode steps at ``rate_hz`` with a zero-order hold of the latest inputs,
in a thread of its own on absolute deadlines t0 + k * period (``cg_common.deadline``, as
ros2_control's update loop; not an rclpy timer): a step that ends after the next deadline skips
it (counted, the schedule does not drift). The inputs arrive on the executor thread; one lock
hands them over. At the end and on /diagnostics the plant reports, rttest-style
(``cg_plant.latency``): period, latency state -> both controls (min / mean / p50 / p99 / max),
wake-up latency, overruns, skipped and missed deadlines, and the real-time settings the OS
granted (``cg_common.rt_settings``).

Faults (docs/faults.md): no valid u_ad within ``mrac_timeout_s`` -> the plant goes on with
u_ad = 0 (WARN on /diagnostics) and takes u_ad back as soon as the MRAC answers validly again; no
valid u_bl within ``baseline_timeout_s`` -> the run ends with an error (exit code 3). Malformed
input messages are rejected and counted, and the last good value stands in for them, but only
until the timeout: a controller whose every answer is rejected (NaN) is a lost controller. The
watchdogs measure the controllers, not the plant: time in which the plant's own process did not
run (SIGSTOP, swap, a long pause: a gap of its 20 ms watchdog timer) does not count against them;
the plant reports such a stall (WARN with its length, ``stalls`` / ``stalled_s``). Every sample
carries the run id (``run_source``) in header.frame_id, and only inputs of this run and of the
current step enter the loop; others are counted as foreign. Before step 0 the plant refuses to
start (exit code 5) while another cg-mrac graph is on the ROS domain (nodes of the graph's names
twice, or other graph publishers of the graph's topics); one appearing mid-run is reported (WARN)
and never mixed in. A publisher that is not of any graph (it lacks the graph's QoS:
``cg_common.ros_node.admitted``) is never matched with the loop; it is named in a WARN.
In lock-step the plant sends y_k again every ``resend_period_s`` while it waits, so a node
restarted mid-run (respawned reference or MRAC) picks the loop up.
"""
from __future__ import annotations

import functools
import os
import threading
import time

from cg_common.cdr_vector import encode_time_message
from cg_common.deadline import DeadlineLoop, set_timer_slack_ns, Tick
from cg_common.entry import stop_signal
from cg_common.exit_codes import EXIT_BASELINE_LOST, EXIT_GRAPH_INCOMPLETE, EXIT_OTHER_GRAPH
from cg_common.interfaces import FIELDS, MATCHED_KEY, NODE_NAMES
from cg_common.node_settings import RunIdSettings
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample, VectorWriter
from cg_common.ros_node import (admitted, publisher_qos, run, subscriber_qos,
                                UnmatchedPublishers)
from cg_common.ros_params import SettingsParameters
from cg_common.rt_settings import RT_OFF
from cg_common.run_source import new_run_id
from cg_plant.latency import LatencyStats
from cg_plant.node_settings import PlantNodeSettings
from cg_plant.plant_settings import PlantSettings
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

__all__ = ['EXIT_BASELINE_LOST', 'EXIT_GRAPH_INCOMPLETE', 'EXIT_OTHER_GRAPH', 'PlantNode',
           'main']

WATCHDOG_PERIOD_S = 0.02
#: A gap of the watchdog timer longer than this is a stall of the plant's own process: reported.
STALL_REPORT_S = 0.5
#: After a reported stall the controllers get this long on top of their timeouts. A stall longer
#: than the DDS participant lease (4 s with config/fastdds_graph.xml) makes the plant and the
#: controllers drop each other; they match again only at the next participant announcement
#: (every 1 s) and the endpoint exchange that follows: after a 5 s SIGSTOP the first answers
#: came 0.16-0.23 s after it (6 stalls; a 3 s one: 0.00-0.06 s) and 1.35 s on a loaded CI
#: machine, where the 1 s MRAC timeout then fired. The plant logs the time ("u_ad back 0.22 s
#: after the stall"). No controller can answer meanwhile, so it is not counted against them.
STALL_REDISCOVERY_S = 3.0
#: How long a conflicting node may stay on the graph before it counts: a node that died without
#: goodbye (SIGKILL) stays listed until its DDS lease expires (4 s with config/fastdds_graph.xml).
GHOST_GRACE_S = 6.0
#: Before step 0 the plant watches the graph at least this long (DDS discovery: a recorder or
#: another graph already on the domain is seen before the plant decides there is none).
DISCOVERY_S = 3.0
#: At the run's end the plant waits up to this long per publisher for every subscriber's
#: acknowledgement (one heartbeat, 50 ms with config/fastdds_graph.xml, when nothing was lost).
DRAIN_ACK_S = 1.0
#: Topics only this graph's own node publishes (the plant: the first two).
_OWN_TOPICS = ('/plant/state', '/plant/applied', '/baseline/output', '/mrac/output',
               '/reference')


def domain_text() -> str:
    """Return ``ROS_DOMAIN_ID=N`` of this process (0 when unset, as ROS takes it)."""
    return f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '') or '0'}"


def _locked(method):
    """Run ``method`` holding the node's step lock (the step thread and the executor's)."""
    @functools.wraps(method)
    def locked(self, *args):
        with self._lock:
            return method(self, *args)
    return locked


class PlantNode(Node):
    """Pitch plant simulator, lock-step or real-time (see module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAMES['plant'])
        # Real time: the step thread and the executor's share the step state under one lock.
        self._lock = threading.Lock()
        self.params = SettingsParameters(self, PlantSettings(), self._on_plant_change)
        self.run_params = SettingsParameters(self, PlantNodeSettings())
        self.run_id = SettingsParameters(self, RunIdSettings()).settings.run_id or new_run_id()
        cfg, run_cfg = self.params.settings, self.run_params.settings
        self.plant = cfg.make_plant()
        self.dt_ns = cfg.dt_ns
        self.n_steps = int(round(run_cfg.duration_s / cfg.dt_s))
        self.realtime = run_cfg.mode == 'realtime'
        self.exit_code: int | None = None
        self._started = False
        self._created_wall = time.monotonic()
        self._all_up_wall: float | None = None
        self._state_wall = 0.0
        self._u_bl: float | None = None   # inputs stamped t_k (lock-step), None = not yet in
        self._u_ad: float | None = None
        self._bl_seen = self._ad_seen = 0.0  # arrival of the last valid input (0: none yet)
        # the first of an unbroken row of rejected inputs (None: the last one was valid)
        self._bl_bad_since: float | None = None
        self._ad_bad_since: float | None = None
        self._last_watch = 0.0  # the watchdog's last run (a long gap: the plant stalled)
        self.stalls = 0
        self.stalled_s = 0.0
        self._resumed: dict[str, float] = {}  # input -> wall time of the last stall's end
        self._good_bl = 0.0                # last good values (ZOH in real time, stand-in)
        self._good_ad = 0.0
        self._mrac = 'ok' if run_cfg.mrac_enabled else 'disabled'
        self.rejected = {'/baseline/output': 0, '/mrac/output': 0}
        self.foreign = {'/baseline/output': 0, '/mrac/output': 0}
        self._seen_bad = 0  # rejected + foreign at the last status
        self._conflict_since: float | None = None  # another graph seen on the domain since
        self._conflict = ''
        self._outsiders = ''  # publishers of the graph's topics that are not of a graph
        self._outsiders_reported = ''
        self._recorder_seen = False
        self._conflict_reported = False
        self._ticking = False
        self._period_s = 0.0
        self._state_bytes = b''
        self._sent_wall = 0.0  # last (re)send of y_k
        self.resends = 0
        self.fallback_steps = 0
        self.mrac_losses = 0
        self.latency = LatencyStats()
        self.rt_granted = RT_OFF  # cg_common.ros_node.run sets what the OS granted
        self._halt = threading.Event()
        self._clock_thread: threading.Thread | None = None
        self._run_wall0 = 0.0
        self._state = VectorWriter('/plant/state', self.run_id)
        self._applied = VectorWriter('/plant/applied', self.run_id)
        self._pub_state = self.create_publisher(JointState, '/plant/state',
                                                publisher_qos('/plant/state'))
        self._pub_applied = self.create_publisher(JointState, '/plant/applied',
                                                  publisher_qos('/plant/applied'))
        self._pub_clock = self.create_publisher(Clock, '/clock', publisher_qos('/clock'))
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               publisher_qos('/diagnostics'))
        # Serialised in and out (cdr_vector): no rclpy message conversions on the step path.
        # Only the graph's publishers are matched (ros_node.subscriber_qos), the others counted.
        self.unmatched = UnmatchedPublishers(self)
        self.create_subscription(JointState, '/baseline/output', self._on_baseline,
                                 subscriber_qos('/baseline/output'), raw=True,
                                 event_callbacks=self.unmatched.callbacks('/baseline/output'))
        if run_cfg.mrac_enabled:
            self.create_subscription(JointState, '/mrac/output', self._on_mrac,
                                     subscriber_qos('/mrac/output'), raw=True,
                                     event_callbacks=self.unmatched.callbacks('/mrac/output'))
        # Before step 0: who of the nodes waited for has matched which publishers (handshake).
        self._matched: dict[str, dict[str, str]] = {}
        self._status_sub = self.create_subscription(DiagnosticArray, '/diagnostics',
                                                    self._on_status, 100)
        self._watchdog = self.create_timer(WATCHDOG_PERIOD_S, self._watch)
        self.create_timer(run_cfg.diagnostics_period_s, self.publish_status)
        self.get_logger().info(
            f'plant ready: run {self.run_id}, {run_cfg.mode}, {self.n_steps} steps of '
            f'{cfg.dt_s} s, mrac {self._mrac}, {domain_text()}; waiting for '
            f'{sorted(self._expected_nodes())}')

    # ---- time and start-up -------------------------------------------------------------
    @property
    def k(self) -> int:
        """Return the current step index."""
        return self.plant.k

    @property
    def t_ns(self) -> int:
        """Return the simulation time of the current step (ns)."""
        return self.plant.k * self.dt_ns

    def _expected_nodes(self) -> set[str]:
        names = {NODE_NAMES['baseline']}
        if self.run_params.settings.reference_enabled:
            names.add(NODE_NAMES['reference'])
        if self._mrac != 'disabled':
            names.add(NODE_NAMES['mrac'])
        if self._recorder_seen:
            names.add(NODE_NAMES['recorder'])
        return names | set(self.run_params.settings.extra_nodes())

    def _other_graph(self) -> str:
        """
        Describe another cg-mrac graph on the domain ('' if none): names twice, publishers.

        Only publishers that offer the graph's QoS (``ros_node.admitted``: a graph node's) count;
        the others are not of any graph, are never matched with the loop and go to
        ``self._outsiders`` (reported, not refused).
        """
        names = [n for n, _ in self.get_node_names_and_namespaces()]
        twice = sorted({n for n in NODE_NAMES.values() if names.count(n) > 1})
        external = not self.run_params.settings.reference_enabled
        allowed = {'/plant/state': 1, '/plant/applied': 1,
                   '/reference': 10 ** 6 if external else 1}
        extra, outsiders = [], []
        for topic in _OWN_TOPICS:
            infos = self.get_publishers_info_by_topic(topic)
            ours = sum(admitted(i.qos_profile) for i in infos)
            if ours > allowed.get(topic, 1):
                extra.append(f'{ours} graph publishers on {topic}')
            if not (external and topic == '/reference'):  # there any publisher is taken
                outsiders += [f'/{i.node_name} on {topic}' for i in infos
                              if not admitted(i.qos_profile)]
        self._outsiders = ', '.join(sorted(outsiders))
        parts = ([f"nodes {', '.join('/' + n for n in twice)} twice"] if twice else []) + extra
        return '; '.join(parts)

    def _check_domain(self, now: float, conflict: str | None = None) -> bool:
        """
        Return True while another graph has been on the domain for GHOST_GRACE_S.

        ``conflict``: ``_other_graph()`` if the caller asked the graph already.
        """
        conflict = self._other_graph() if conflict is None else conflict
        if not conflict:
            self._conflict_since, self._conflict = None, ''
            return False
        self._conflict = conflict
        if self._conflict_since is None:
            self._conflict_since = now
        return now - self._conflict_since >= GHOST_GRACE_S

    def _missing_nodes(self) -> set[str]:
        on_state = {i.node_name for i in self.get_subscriptions_info_by_topic('/plant/state')}
        on_applied = {i.node_name for i in
                      self.get_subscriptions_info_by_topic('/plant/applied')}
        extra = set(self.run_params.settings.extra_nodes())
        if self._recorder_seen:
            extra.add(NODE_NAMES['recorder'])
        missing = (self._expected_nodes() - extra - on_state) | (extra - on_state - on_applied)
        if not missing and self._pub_state.get_subscription_count() < len(on_state):
            missing = {'(matching /plant/state)'}
        if not missing and self._pub_applied.get_subscription_count() < len(on_applied):
            missing = {'(matching /plant/applied)'}  # an input-aware MRAC needs every record
        if not missing:
            missing = self._unmatched(extra)
        return missing

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            matched = {v.key[len(MATCHED_KEY):]: v.value for v in status.values
                       if v.key.startswith(MATCHED_KEY)}
            if matched:
                self._matched[status.name] = matched

    def _run_topics(self) -> set[str]:
        """Return the per-step topics this run publishes (the handshake checks them)."""
        skip = set()
        if self._mrac == 'disabled':
            skip.add('/mrac/output')
        if not self.run_params.settings.reference_enabled:
            skip.add('/reference')
        return (set(FIELDS) | {'/clock'}) - skip

    def _unmatched(self, waited: set[str]) -> set[str]:
        """Return '<node> <topic>' for each topic a waited-for node has not matched yet."""
        out = set()
        for node in waited:
            matched = self._matched.get(node)
            if matched is None:
                if node == NODE_NAMES['recorder']:  # it always reports: wait for it
                    out.add(f'{node} (its matched-publishers status)')
                continue
            out |= {f'{node} {topic}' for topic in self._run_topics() & set(matched)
                    if not matched[topic].isdigit() or int(matched[topic]) < 1}
        return out

    def _start(self) -> None:
        self._started = True
        self._run_wall0 = time.monotonic()
        self.destroy_subscription(self._status_sub)  # the handshake is over
        self.get_logger().info('all nodes up: step 0')
        self._publish_state()

    def _start_clock(self) -> None:
        """Real time: step 0 is answered (u_bl_0 in); the step thread starts now."""
        rate = self.run_params.settings.rate_hz or 1.0 / self.params.settings.dt_s
        self._period_s = 1.0 / rate
        self.latency.period_s = self._period_s
        self._run_wall0 = time.monotonic()
        self._ticking = True
        loop = DeadlineLoop(int(round(1e9 / rate)))
        self._clock_thread = threading.Thread(target=self._clock_loop, args=(loop,),
                                              name='plant-step', daemon=True)
        self._clock_thread.start()

    def _clock_loop(self, loop: DeadlineLoop) -> None:
        """Run the step thread: one step per deadline of ``loop`` until the run ends."""
        set_timer_slack_ns(1)  # wake-ups not merged (a SCHED_FIFO thread has no slack anyway)
        while not self._halt.is_set():
            tick = loop.wait()
            with self._lock:
                if self._halt.is_set() or self.exit_code is not None or self.k >= self.n_steps:
                    return
                self._tick(tick)

    def _stop_clock(self) -> None:
        """End the step thread (it finishes the step it is in)."""
        self._halt.set()
        thread = self._clock_thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)

    # ---- inputs -----------------------------------------------------------------------
    def _read(self, topic: str, data: bytes,
              last_good: float) -> tuple[int | None, float, bool]:
        """
        Return (stamp, first value, valid) of an input of this run; stamp None if it is not one.

        A malformed input of this run gives its stamp, ``last_good`` (it stands in) and
        valid False; an input of another run (foreign) or without a readable stamp gives stamp
        None.
        """
        try:
            t_ns, frame_id, values = read_sample(topic, data)
            value = float(values[0])
        except MessageError as err:
            if err.frame_id is not None and err.frame_id != self.run_id:
                self.foreign[topic] += 1
                return None, last_good, False
            self.rejected[topic] += 1
            self.get_logger().warn(f'rejected message #{self.rejected[topic]} on {topic}: {err}; '
                                   f'holding {last_good}', throttle_duration_sec=1.0)
            return err.t_ns, last_good, False
        if frame_id != self.run_id:
            self.foreign[topic] += 1
            self.get_logger().warn(f'{topic}: sample of another run ({frame_id!r}, this run '
                                   f'{self.run_id!r}) ignored', throttle_duration_sec=1.0)
            return None, last_good, False
        return t_ns, value, True

    @_locked
    def _on_baseline(self, data: bytes) -> None:
        t_ns, value, valid = self._read('/baseline/output', data, self._good_bl)
        if t_ns is None:
            return
        self._good_bl = value
        # A rejected answer stands in for the step, but does not show the baseline alive.
        if valid:
            self._bl_seen, self._bl_bad_since = time.monotonic(), None
            self._back_after_stall('u_bl')
        elif self._bl_bad_since is None:
            self._bl_bad_since = time.monotonic()
        if self.realtime:
            self.latency.answered(t_ns, time.monotonic())
        if self._started and t_ns == self.t_ns and self._u_bl is None:
            self._u_bl = value
            if self.realtime and not self._ticking:
                self._start_clock()
            self._try_step()

    @_locked
    def _on_mrac(self, data: bytes) -> None:
        t_ns, value, valid = self._read('/mrac/output', data, self._good_ad)
        if t_ns is None:
            return
        self._good_ad = value
        # Only a valid u_ad shows the MRAC alive (an MRAC that sends only NaN is lost).
        if valid:
            self._ad_seen, self._ad_bad_since = time.monotonic(), None
            self._back_after_stall('u_ad')
        elif self._ad_bad_since is None:
            self._ad_bad_since = time.monotonic()
        if self.realtime:
            self.latency.answered(t_ns, time.monotonic())
        if self._mrac == 'lost':
            if not valid:
                return
            self._mrac = 'ok'
            self._report(DiagnosticStatus.OK, 'mrac back: u_ad applied again')
        if self._started and t_ns == self.t_ns and self._u_ad is None:
            self._u_ad = value
            self._try_step()

    # ---- stepping ---------------------------------------------------------------------
    def _publish_state(self) -> None:
        y = self.plant.measure()
        self._u_bl = self._u_ad = None
        state = self._state_bytes = self._state.fill(self.t_ns, y)
        self._state_wall = self._sent_wall = time.monotonic()
        if self.realtime:
            self.latency.published(self.t_ns, self._state_wall, 1 + (self._mrac == 'ok'))
        self._pub_state.publish(state)  # the critical message first, then the clock
        self._pub_clock.publish(encode_time_message(self.t_ns))  # rosgraph_msgs/Clock

    def _inputs_in(self) -> bool:
        return self._u_bl is not None and (self._mrac != 'ok' or self._u_ad is not None)

    def _try_step(self) -> None:
        if self.realtime or not self._inputs_in():
            return
        self._advance(self._u_bl, self._u_ad if self._u_ad is not None else 0.0)

    def _advance(self, u_bl: float, u_ad: float) -> None:
        mrac_ok = self._mrac == 'ok' and (self._u_ad is not None or self.realtime)
        if not mrac_ok:
            u_ad = 0.0
            self.fallback_steps += self._mrac != 'disabled'
        t_ns, x = self.t_ns, self.plant.x
        applied = self.plant.step(u_bl + u_ad)
        record = self._applied.fill(
            t_ns, (applied.u_applied, u_bl, u_ad, x[0], x[1], applied.s, float(mrac_ok),
                   applied.elevator))
        if self.k >= self.n_steps:
            self._pub_applied.publish(record)
            self._finish(0, f'run complete: {self.n_steps} steps')
        else:
            # y_{k+1} first: the controllers work on it while the plant sends the record of k.
            self._publish_state()
            self._pub_applied.publish(record)

    def _tick(self, tick: Tick) -> None:
        """Real-time step: apply the latest inputs (ZOH), then sense and publish the next y."""
        self.latency.tick(tick.late_ns * 1e-9, tick.skipped, self._inputs_in())
        self._advance(self._good_bl, self._good_ad)

    # ---- watchdog, faults, end --------------------------------------------------------
    def _stalled(self, now: float) -> None:
        """
        Discount a gap of the watchdog timer from the controllers' waits (the plant stalled).

        The timer fires every WATCHDOG_PERIOD_S; a longer gap is time in which this process did
        not run (SIGSTOP, swap, a long pause) and so could neither send states nor take answers:
        it does not count against any controller. A gap over STALL_REPORT_S is reported, and
        the controllers also get STALL_REDISCOVERY_S for DDS to match them with the plant again.
        """
        gap = now - self._last_watch if self._last_watch else 0.0
        self._last_watch = now
        lost = gap - 2 * WATCHDOG_PERIOD_S
        if not self._started or lost <= 0.0:
            return
        # The controllers' clocks also get the rediscovery time; the re-send clock does not (a
        # re-send is what brings y_k to a controller that has just matched again).
        reported = gap >= STALL_REPORT_S
        grace = lost + (STALL_REDISCOVERY_S if reported else 0.0)
        for name, extra in (('_bl_seen', grace), ('_ad_seen', grace), ('_bl_bad_since', grace),
                            ('_ad_bad_since', grace), ('_state_wall', grace),
                            ('_sent_wall', lost)):
            if getattr(self, name):
                setattr(self, name, getattr(self, name) + extra)
        if reported:
            self.stalls += 1
            self.stalled_s += gap
            self._resumed = {'u_bl': now, 'u_ad': now} if self._mrac == 'ok' else {'u_bl': now}
            self._report(DiagnosticStatus.WARN,
                         f'plant stalled for {gap:.2f} s at t = {self.t_ns * 1e-9:.3f} s (its '
                         'own process did not run: SIGSTOP, swap, a long pause); the '
                         "controllers' watchdogs do not count it")

    def _back_after_stall(self, what: str) -> None:
        """Log how long the first valid ``what`` took after a stall (DDS rediscovery)."""
        resumed = self._resumed.pop(what, None)
        if resumed is not None:
            self.get_logger().info(f'{what} back {time.monotonic() - resumed:.2f} s after the '
                                   'stall')

    @_locked
    def _watch(self) -> None:
        if self.exit_code is not None:
            return
        now = time.monotonic()
        self._stalled(now)
        cfg = self.run_params.settings
        if not self._started:
            if not self._recorder_seen and NODE_NAMES['recorder'] in {
                    n for n, _ in self.get_node_names_and_namespaces()}:
                # A recorder on the graph records this run: wait for it like for wait_for.
                self._recorder_seen = True
                self.get_logger().info('recorder on the graph: waiting for it before step 0')
            if self._check_domain(now):
                self._finish(EXIT_OTHER_GRAPH, f'another cg-mrac graph is on {domain_text()} '
                             f'({self._conflict}): not starting; stop it or use another '
                             'ROS_DOMAIN_ID')
                return
            if now - self._created_wall < DISCOVERY_S:
                return
            missing = self._missing_nodes()
            if not missing and self._conflict:
                return  # wait: a killed node's ghost goes within GHOST_GRACE_S
            if not missing and (cfg.extra_nodes() or self._recorder_seen):
                # The plant sees the extra node (recorder) subscribed, but the other publishers
                # (baseline, reference, MRAC) may match it a little later: give discovery time.
                self._all_up_wall = self._all_up_wall or now
                if now - self._all_up_wall >= cfg.wait_for_settle_s:
                    self._start()
            elif not missing:
                self._start()
            elif now - self._created_wall > cfg.start_timeout_s:
                self._finish(EXIT_GRAPH_INCOMPLETE, f'graph incomplete after '
                             f'{cfg.start_timeout_s} s: still waiting for {sorted(missing)}')
            return
        if not self._inputs_in():
            self._resend(now)
        bl_wait, bl_why, bl_first = self._waited(now, self._bl_seen, self._bl_bad_since,
                                                 self._u_bl is None, 'u_bl')
        ad_wait, ad_why, ad_first = self._waited(now, self._ad_seen, self._ad_bad_since,
                                                 self._u_ad is None, 'u_ad')
        bl_timeout = cfg.start_timeout_s if bl_first else cfg.baseline_timeout_s
        ad_timeout = cfg.start_timeout_s if ad_first else cfg.mrac_timeout_s
        if bl_wait > bl_timeout:
            self._finish(EXIT_BASELINE_LOST, f'baseline lost: {bl_why} for {bl_timeout} s at '
                         f't = {self.t_ns * 1e-9:.3f} s; ending the run')
            return
        if self._mrac == 'ok' and ad_wait > ad_timeout:
            self._mrac = 'lost'
            self.mrac_losses += 1
            self._report(DiagnosticStatus.WARN,
                         f'mrac lost: {ad_why} for {ad_timeout} s at t = {self.t_ns * 1e-9:.3f} s;'
                         ' continuing on u_bl alone (u_ad = 0)')
            self._try_step()

    def _waited(self, now: float, seen: float, bad_since: float | None, pending: bool,
                what: str) -> tuple[float, str, bool]:
        """
        Return (how long a controller has not served the loop, why, first answer still due).

        Real time: since its last valid answer (or the clock's start). Lock-step: since the state
        it has not answered yet, or since the first of an unbroken row of rejected answers (the
        stand-ins keep the lock-step going, they do not make the controller alive).
        """
        if self.realtime:
            why = f'every {what} rejected' if bad_since is not None else f'no {what}'
            return now - max(seen, self._run_wall0), why, seen == 0.0
        waiting = now - self._state_wall if pending else 0.0
        rejected = now - bad_since if bad_since is not None else 0.0
        why = f'every {what} rejected' if rejected >= waiting else f'no {what}'
        return max(waiting, rejected), why, self.k == 0 and seen == 0.0

    def _resend(self, now: float) -> None:
        """Lock-step: send y_k again while its inputs are late (a restarted node needs it)."""
        period = self.run_params.settings.resend_period_s
        if self.realtime or not period or not self._state_bytes or now - self._sent_wall < period:
            return
        self._sent_wall = now
        self.resends += 1
        self._pub_state.publish(self._state_bytes)

    def _finish(self, code: int, message: str) -> None:
        self.exit_code = code
        level = DiagnosticStatus.OK if code == 0 else DiagnosticStatus.ERROR
        self._report(level, message)
        self._watchdog.cancel()

    def drain(self) -> None:
        """Run ended: wait (briefly) until subscribers acknowledged everything published."""
        self._stop_clock()
        if stop_signal() is not None:
            return  # stopped by a signal: end at once
        late = [pub.topic_name for pub in (self._pub_applied, self._pub_state, self._pub_diag)
                if not pub.wait_for_all_acked(Duration(seconds=DRAIN_ACK_S))]
        if late:
            # A subscriber (the recorder) did not confirm the end of the run: it may miss it.
            self.get_logger().warning(f'not every subscriber acknowledged {", ".join(late)} '
                                      f'within {DRAIN_ACK_S:g} s of the end: a recording may '
                                      'lack the last samples')

    def on_shutdown(self) -> None:
        """Log the run summary (steps/s, faults, the real-time report)."""
        self._stop_clock()
        self.get_logger().info('summary: ' + ', '.join(f'{k}={v}' for k, v in self._values()))

    # ---- diagnostics ------------------------------------------------------------------
    def _values(self) -> list[tuple[str, object]]:
        elapsed = time.monotonic() - self._run_wall0 if self._started else 0.0
        values = [('step', self.k), ('t_s', self.t_ns * 1e-9), ('n_steps', self.n_steps),
                  ('mode', self.run_params.settings.mode), ('mrac', self._mrac),
                  ('mrac_losses', self.mrac_losses), ('fallback_steps', self.fallback_steps),
                  ('rejected_u_bl', self.rejected['/baseline/output']),
                  ('rejected_u_ad', self.rejected['/mrac/output']),
                  ('foreign_u_bl', self.foreign['/baseline/output']),
                  ('foreign_u_ad', self.foreign['/mrac/output']),
                  ('resends', self.resends), ('stalls', self.stalls),
                  ('stalled_s', round(self.stalled_s, 3)), ('run_id', self.run_id),
                  ('other_graph', self._conflict),
                  ('outside_publishers', self._outsiders),
                  ('unmatched_publishers', self.unmatched.total),
                  ('steps_per_s', round(self.k / elapsed, 1) if elapsed > 0 else 0.0)]
        if self.realtime:
            values += self.latency.summary() + self.rt_granted.values()
        return values

    def _report(self, level: bytes, message: str) -> None:
        # One call site per severity: rclpy refuses to change the severity of a call site.
        if level == DiagnosticStatus.OK:
            self.get_logger().info(message)
        elif level == DiagnosticStatus.WARN:
            self.get_logger().warn(message)
        else:
            self.get_logger().error(message)
        self._pub_diag.publish(diagnostic_array(self.t_ns, 'plant', level, message,
                                                self._values(), hardware_id='plant'))

    def publish_status(self) -> None:
        """Periodic health on /diagnostics (the graph is asked outside the step lock)."""
        conflict = self._other_graph() if self._started and self.exit_code is None else None
        with self._lock:
            self._publish_status(conflict)

    def _publish_status(self, conflict: str | None) -> None:
        if self.exit_code is not None:
            return
        bad_now = sum(self.rejected.values()) + sum(self.foreign.values())
        bad, self._seen_bad = bad_now - self._seen_bad, bad_now
        if self._started:
            self._check_domain(time.monotonic(), conflict)
            if self._outsiders and self._outsiders != self._outsiders_reported:
                # Not another graph: publishers without the graph's QoS, which DDS never
                # matches with the loop (a user's node, ros2 topic pub, a flood): named once
                # per change, besides the period's status.
                self._outsiders_reported = self._outsiders
                self._report(DiagnosticStatus.WARN, (
                    f'publisher(s) not of this graph on {domain_text()}: {self._outsiders}; '
                    'their QoS offers no graph lease, so DDS does not match them with the loop '
                    'and none of their samples reach it'))
        if not self._started:
            level, message = DiagnosticStatus.OK, 'waiting for nodes'
        elif self._mrac == 'lost':
            level, message = DiagnosticStatus.WARN, 'mrac lost: running on u_bl alone'
        elif self._conflict and time.monotonic() - self._conflict_since >= GHOST_GRACE_S:
            level, message = DiagnosticStatus.WARN, (
                f'another cg-mrac graph on {domain_text()} ({self._conflict}): its samples are '
                'ignored')
            if not self._conflict_reported:
                self._conflict_reported = True
                self._report(level, message)
                return
        elif bad:
            level, message = DiagnosticStatus.WARN, (
                f'{bad} input message(s) rejected or foreign in the last period')
        else:
            level, message = DiagnosticStatus.OK, 'running'
        self._pub_diag.publish(diagnostic_array(self.t_ns, 'plant', level, message,
                                                self._values(), hardware_id='plant'))

    # ---- live parameters --------------------------------------------------------------
    @_locked
    def _on_plant_change(self, settings: PlantSettings, changed: frozenset) -> None:
        """
        Apply live plant settings from the next step.

        c.g. schedule and elevator limit are swapped in; a noise change rebuilds the plant at
        the same state (servo deflection and delayed commands included), restarting the noise
        sequence from ``seed``. Servo and delay settings are read-only.
        """
        if changed & {'noise_alpha_rad', 'noise_q_rad_s'}:
            new = settings.make_plant()
            new.continue_from(self.plant)
            self.plant = new
        else:
            self.plant.schedule = settings.schedule()
            self.plant.u_limit_rad = settings.u_limit_rad or None
        self.get_logger().info(f'plant settings now {settings} (from step {self.k + 1})')


def main(args: list[str] | None = None) -> None:
    """Entry point ``plant_node``; exit code 0 when the run completes."""
    raise SystemExit(run(PlantNode, args))


if __name__ == '__main__':
    main()
