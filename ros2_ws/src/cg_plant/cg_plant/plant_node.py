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

Per step k (t_k = k * dt_ns), as in ``cg_sim.simulator``: ``PitchPlant.measure()`` gives y_k on
/plant/state; once u_bl and u_ad stamped t_k are in, ``PitchPlant.step(u_bl + u_ad)`` applies them
and /plant/applied reports what was applied. Lock-step advances when both inputs of step k
arrived; real time steps at ``rate_hz`` on the latest inputs (``cg_plant.rt_stepper``). Before
step 0 the ``cg_plant.start_gate`` waits for the graph. This module keeps the steps, the inputs,
the watchdogs (``cg_plant.watchdog``) and the fallback to u_ad = 0 (docs/faults.md), and the
re-sends of y_k.

Over 400 lines: the inputs, steps, watchdog and status share one locked state.
"""
from __future__ import annotations

import functools
import threading
import time

from cg_common.cdr_vector import encode_time_message
from cg_common.deadline import Tick
from cg_common.entry import stop_signal
from cg_common.exit_codes import EXIT_BASELINE_LOST, EXIT_GRAPH_INCOMPLETE, EXIT_OTHER_GRAPH
from cg_common.interfaces import FIELDS, NODE_NAMES
from cg_common.node_settings import RunIdSettings
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample, VectorWriter
from cg_common.ros_node import (admitted, publisher_qos, run, RunHooks, subscriber_qos,
                                UnmatchedPublishers)
from cg_common.ros_params import SettingsParameters
from cg_common.rt_settings import RT_OFF
from cg_common.run_source import new_run_id
from cg_plant.latency import LatencyStats
from cg_plant.node_settings import PlantNodeSettings
from cg_plant.plant_settings import PlantSettings
from cg_plant.rt_stepper import RealTimeStepper
from cg_plant.start_gate import (domain_text, GHOST_GRACE_S, INCOMPLETE, OTHER_GRAPH, START,
                                 StartGate)
from cg_plant.watchdog import InputWatch, StallWatch, WATCHDOG_PERIOD_S
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

__all__ = ['EXIT_BASELINE_LOST', 'EXIT_GRAPH_INCOMPLETE', 'EXIT_OTHER_GRAPH', 'PlantNode',
           'main']

#: At the run's end the plant waits up to this long per publisher for every subscriber's
#: acknowledgement (one heartbeat, 50 ms with config/fastdds_graph.xml, when nothing was lost).
DRAIN_ACK_S = 1.0
_ENGAGED = FIELDS['/mrac/output'].index('engaged')


def _locked(method):
    """Run ``method`` holding the node's step lock (the step thread and the executor's)."""
    @functools.wraps(method)
    def locked(self, *args):
        with self._lock:
            return method(self, *args)
    return locked


class PlantNode(Node, RunHooks):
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
        self._state_wall = 0.0
        self._u_bl: float | None = None   # inputs stamped t_k (lock-step), None = not yet in
        self._u_ad: float | None = None
        self._bl, self._ad = InputWatch('u_bl'), InputWatch('u_ad')  # the controllers' times
        self._stall = StallWatch()  # gaps of the watchdog timer: the plant stalled
        self._good_bl = 0.0                # last good values (ZOH in real time, stand-in)
        self._good_ad = 0.0
        self._good_engaged = True          # the MRAC's engaged flag of its last good answer
        self._mrac = 'ok' if run_cfg.mrac_enabled else 'disabled'
        self.rejected = {'/baseline/output': 0, '/mrac/output': 0}
        self.foreign = {'/baseline/output': 0, '/mrac/output': 0}
        self._seen_bad = 0  # rejected + foreign at the last status
        self._outsiders_reported = ''
        self._conflict_reported = False
        self._state_bytes = b''
        self._sent_wall = 0.0  # last (re)send of y_k
        self.resends = 0
        self.fallback_steps = 0
        self.mrac_losses = 0
        self.latency = LatencyStats()
        self.rt_granted = RT_OFF  # cg_common.ros_node.run sets what the OS granted
        self._stepper = RealTimeStepper(self._lock, self._tick, self._done)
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
        self.gate = StartGate(self, self._pub_state, self._pub_applied, self.run_params,
                              mrac_enabled=run_cfg.mrac_enabled, admitted=admitted,
                              now=time.monotonic())
        # Before step 0: who of the nodes waited for has matched which publishers (handshake).
        self._status_sub = self.create_subscription(DiagnosticArray, '/diagnostics',
                                                    self.gate.on_status, 100)
        self._watchdog = self.create_timer(WATCHDOG_PERIOD_S, self._watch)
        self.create_timer(run_cfg.diagnostics_period_s, self.publish_status)
        self.get_logger().info(
            f'plant ready: run {self.run_id}, {run_cfg.mode}, {self.n_steps} steps of '
            f'{cfg.dt_s} s, mrac {self._mrac}, {domain_text()}; waiting for '
            f'{sorted(self.gate.expected_nodes())}')

    # ---- time and start-up -------------------------------------------------------------
    @property
    def k(self) -> int:
        """Return the current step index."""
        return self.plant.k

    @property
    def t_ns(self) -> int:
        """Return the simulation time of the current step (ns)."""
        return self.plant.k * self.dt_ns

    def _start(self) -> None:
        self._started = True
        self._run_wall0 = time.monotonic()
        self.destroy_subscription(self._status_sub)  # the handshake is over
        self.get_logger().info('all nodes up: step 0')
        self._publish_state()

    def _start_clock(self) -> None:
        """Real time: step 0 is answered (u_bl_0 in); the step thread starts now."""
        rate = self.run_params.settings.rate_hz or 1.0 / self.params.settings.dt_s
        self.latency.period_s = 1.0 / rate
        self._run_wall0 = time.monotonic()
        self._stepper.start(rate)

    def _done(self) -> bool:
        """Return True once the run has ended or has taken its last step (the step thread)."""
        return self.exit_code is not None or self.k >= self.n_steps

    def _stop_clock(self) -> None:
        """End the step thread (it finishes the step it is in)."""
        self._stepper.stop()

    # ---- inputs -----------------------------------------------------------------------
    def _read(self, topic: str, data: bytes,
              last_good: float) -> tuple[int | None, float, bool, np.ndarray | None]:
        """
        Return (stamp, first value, valid, values) of an input of this run (stamp None if not).

        A malformed input of this run gives its stamp, ``last_good`` (it stands in), valid
        False and values None; an input of another run (foreign) or without a readable stamp
        gives stamp None.
        """
        try:
            t_ns, frame_id, values = read_sample(topic, data)
            value = float(values[0])
        except MessageError as err:
            if err.frame_id is not None and err.frame_id != self.run_id:
                self.foreign[topic] += 1
                return None, last_good, False, None
            self.rejected[topic] += 1
            self.get_logger().warn(f'rejected message #{self.rejected[topic]} on {topic}: {err}; '
                                   f'holding {last_good}', throttle_duration_sec=1.0)
            return err.t_ns, last_good, False, None
        if frame_id != self.run_id:
            self.foreign[topic] += 1
            self.get_logger().warn(f'{topic}: sample of another run ({frame_id!r}, this run '
                                   f'{self.run_id!r}) ignored', throttle_duration_sec=1.0)
            return None, last_good, False, None
        return t_ns, value, True, values

    @_locked
    def _on_baseline(self, data: bytes) -> None:
        t_ns, value, valid, _ = self._read('/baseline/output', data, self._good_bl)
        if t_ns is None:
            return
        self._good_bl = value
        # A rejected answer stands in for the step, but does not show the baseline alive.
        self._answered(self._bl, valid)
        if self.realtime:
            self.latency.answered(t_ns, time.monotonic())
        if self._started and t_ns == self.t_ns and self._u_bl is None:
            self._u_bl = value
            if self.realtime and not self._stepper.running:
                self._start_clock()
            self._try_step()

    @_locked
    def _on_mrac(self, data: bytes) -> None:
        t_ns, value, valid, values = self._read('/mrac/output', data, self._good_ad)
        if t_ns is None:
            return
        self._good_ad = value
        if values is not None:  # an inactive MRAC answers u_ad = 0, engaged = 0: not a fault
            self._good_engaged = bool(values[_ENGAGED] > 0.5)
        # Only a valid u_ad shows the MRAC alive (an MRAC that sends only NaN is lost).
        self._answered(self._ad, valid)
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
                   applied.elevator, float(mrac_ok and self._good_engaged)))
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

        Time in which this process did not run (SIGSTOP, swap, a long pause) does not count
        against any controller (``cg_plant.watchdog``); a long gap is also reported.
        """
        stall = self._stall.check(now, self._started)
        if stall is None:
            return
        # The controllers' clocks also get the rediscovery time; the re-send clock does not (a
        # re-send is what brings y_k to a controller that has just matched again).
        self._bl.shift(stall.grace_s)
        self._ad.shift(stall.grace_s)
        if self._state_wall:
            self._state_wall += stall.grace_s
        if self._sent_wall:
            self._sent_wall += stall.lost_s
        if stall.reported:
            self._bl.resumed = now
            self._ad.resumed = now if self._mrac == 'ok' else None
            self._report(DiagnosticStatus.WARN,
                         f'plant stalled for {stall.gap_s:.2f} s at t = {self.t_ns * 1e-9:.3f} s '
                         '(its own process did not run: SIGSTOP, swap, a long pause); the '
                         "controllers' watchdogs do not count it")

    def _answered(self, watch: InputWatch, valid: bool) -> None:
        """Note an answer of this run; log how long the first valid one took after a stall."""
        back_s = watch.took(valid, time.monotonic())
        if back_s is not None:
            self.get_logger().info(f'{watch.name} back {back_s:.2f} s after the stall')

    @_locked
    def _watch(self) -> None:
        if self.exit_code is not None:
            return
        now = time.monotonic()
        self._stalled(now)
        cfg = self.run_params.settings
        if not self._started:
            self._await_start(now)
            return
        if not self._inputs_in():
            self._resend(now)
        bl_wait, bl_why, bl_first = self._waited(now, self._bl, self._u_bl is None)
        ad_wait, ad_why, ad_first = self._waited(now, self._ad, self._u_ad is None)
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

    def _await_start(self, now: float) -> None:
        """Before step 0: start, or end the run, as the start gate decides."""
        gate = self.gate
        if gate.notice_recorder():
            # A recorder on the graph records this run: wait for it like for wait_for.
            self.get_logger().info('recorder on the graph: waiting for it before step 0')
        verdict = gate.verdict(now)
        if verdict == OTHER_GRAPH:
            self._finish(EXIT_OTHER_GRAPH, f'another cg-mrac graph is on {domain_text()} '
                         f'({gate.conflict}): not starting; stop it or use another '
                         'ROS_DOMAIN_ID')
        elif verdict == START:
            self._start()
        elif verdict == INCOMPLETE:
            timeout = self.run_params.settings.start_timeout_s
            self._finish(EXIT_GRAPH_INCOMPLETE, f'graph incomplete after {timeout} s: still '
                         f'waiting for {sorted(gate.missing)}')

    def _waited(self, now: float, watch: InputWatch, pending: bool) -> tuple[float, str, bool]:
        """Return (how long ``watch``'s controller has not served the loop, why, first due)."""
        return watch.waited(now, realtime=self.realtime, run_wall0=self._run_wall0,
                            pending=pending, state_wall=self._state_wall, first_step=self.k == 0)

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

    def before_shutdown(self) -> None:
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
                  ('resends', self.resends), ('stalls', self._stall.stalls),
                  ('stalled_s', round(self._stall.stalled_s, 3)), ('run_id', self.run_id),
                  ('other_graph', self.gate.conflict),
                  ('outside_publishers', self.gate.outsiders),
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
        conflict = self.gate.other_graph() if self._started and self.exit_code is None else None
        with self._lock:
            self._publish_status(conflict)

    def _publish_status(self, conflict: str | None) -> None:
        if self.exit_code is not None:
            return
        bad_now = sum(self.rejected.values()) + sum(self.foreign.values())
        bad, self._seen_bad = bad_now - self._seen_bad, bad_now
        if self._started:
            self.gate.check_domain(time.monotonic(), conflict)
            outsiders = self.gate.outsiders
            if outsiders and outsiders != self._outsiders_reported:
                # Not another graph: publishers without the graph's QoS, which DDS never
                # matches with the loop (a user's node, ros2 topic pub, a flood): named once
                # per change, besides the period's status.
                self._outsiders_reported = outsiders
                self._report(DiagnosticStatus.WARN, (
                    f'publisher(s) not of this graph on {domain_text()}: {outsiders}; '
                    'their QoS offers no graph lease, so DDS does not match them with the loop '
                    'and none of their samples reach it'))
        if not self._started:
            level, message = DiagnosticStatus.OK, 'waiting for nodes'
        elif self._mrac == 'lost':
            level, message = DiagnosticStatus.WARN, 'mrac lost: running on u_bl alone'
        elif self.gate.conflict and time.monotonic() - self.gate.conflict_since >= GHOST_GRACE_S:
            level, message = DiagnosticStatus.WARN, (
                f'another cg-mrac graph on {domain_text()} ({self.gate.conflict}): its samples '
                'are ignored')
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
