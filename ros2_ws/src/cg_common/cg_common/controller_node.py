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
The shared shape of the controller nodes: pair y_k with r_k, step, publish, report health.

A subclass (``BaselineNode``, ``MracNode``) implements ``compute(t_ns, y, r)`` (its pure step
function, then ``publish_output``) and, if its law has state, ``on_new_run``. It inherits
(docs/faults.md):

- run-id checks: only samples of this node's run (``RunSource``: the run id in header.frame_id)
  enter the loop, others are counted as foreign; a new plant run re-synchronises and calls
  ``on_new_run``; stale, duplicate and far-ahead state stamps change nothing (``SamplePairing``);
- the early-reference queue: r samples that arrive before their run's first state are kept
  (``_EARLY_REFERENCES``) and paired once the run is adopted;
- re-sent answers: a state the plant sends again (a lost answer) gets the same bytes again;
- stand-in values: a malformed state of this run is rejected and counted, and the last good
  state stands in, so the lock-step goes on; with ``external_reference`` the newest r is held;
- the /diagnostics status: WARN while samples are dropped or rejected, ERROR when states arrive
  but none could be used (``status_values`` adds the subclass's key/values).
"""
from __future__ import annotations

from collections import deque

from cg_common.node_settings import RunIdSettings, SampleTimeSettings, StateInputSettings
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample, VectorWriter
from cg_common.ros_node import publisher_qos, RunHooks, subscriber_qos, UnmatchedPublishers
from cg_common.ros_params import SettingsParameters
from cg_common.run_source import FOREIGN, NEW_RUN, RunSource
from cg_common.sample_pairing import AHEAD, DUPLICATE, OK, SamplePairing, STALE
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

__all__ = ['ControllerNode']

DIAGNOSTICS_PERIOD_S = 1.0
#: Reference samples of a run not adopted yet, kept for when its first state arrives (the
#: reference node may publish up to 500 samples ahead: ReferenceNodeSettings.ahead_samples).
_EARLY_REFERENCES = 1024


class ControllerNode(Node, RunHooks):
    """Base of the baseline and MRAC nodes (see module docstring)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.sample_time = SettingsParameters(self, SampleTimeSettings())
        inputs = SettingsParameters(self, StateInputSettings()).settings
        self.external_reference = inputs.external_reference
        self.newest_state_only = inputs.newest_state_only
        self.source = RunSource(SettingsParameters(self, RunIdSettings()).settings.run_id)
        self.pairing = SamplePairing(self.sample_time.settings.dt_ns)
        self.rejected = {'/plant/state': 0, '/reference': 0}
        self.foreign_reference = 0
        self.steps = 0
        self._last_y: np.ndarray | None = None
        self._held_r = 0.0  # external reference: the newest value
        self._last_t_ns = 0
        self._early: deque = deque(maxlen=_EARLY_REFERENCES)
        self._outputs: list[VectorWriter] = []
        self._last_output: tuple | None = None  # (publisher, bytes) of the newest answer
        self.resent = 0
        self._seen = self._period_counts()
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               publisher_qos('/diagnostics'))
        # newest only (real time): a controller behind skips stale states.
        # raw=True: the callbacks get the serialised bytes (cdr_vector, much cheaper to parse).
        # Only the graph's publishers are matched (ros_node.subscriber_qos), the others counted;
        # with an external reference /reference takes any publisher.
        self.unmatched = UnmatchedPublishers(self)
        self.create_subscription(JointState, '/plant/state', self._on_state,
                                 subscriber_qos('/plant/state',
                                                newest_only=inputs.newest_state_only),
                                 raw=True,
                                 event_callbacks=self.unmatched.callbacks('/plant/state'))
        self.create_subscription(JointState, '/reference', self._on_reference,
                                 subscriber_qos('/reference',
                                                any_publisher=self.external_reference),
                                 raw=True, event_callbacks=self.unmatched.callbacks('/reference'))
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_status)

    @property
    def dt_s(self) -> float:
        """Sample time (s)."""
        return self.sample_time.settings.dt_s

    def output(self, topic: str) -> VectorWriter:
        """Return a writer for ``topic`` whose samples carry this node's run id."""
        writer = VectorWriter(topic, self.source.run_id or '')
        self._outputs.append(writer)
        return writer

    def compute(self, t_ns: int, y: np.ndarray, r: float) -> None:
        """Step the law for the sample stamped ``t_ns``; ``publish_output`` it (subclass)."""
        raise NotImplementedError

    def publish_output(self, publisher, data: bytes) -> None:
        """Publish this node's answer to the newest state (kept: it is re-sent on request)."""
        self._last_output = (publisher, data)
        publisher.publish(data)

    def on_new_run(self) -> None:
        """Reset the law to its initial state: a new plant run starts (subclass)."""

    def status_values(self) -> list[tuple[str, object]]:
        """Extra key/values of the /diagnostics status (subclass may extend)."""
        return []

    # ---- inputs -----------------------------------------------------------------------
    def _on_state(self, data: bytes) -> None:
        err = None
        try:
            t_ns, frame_id, y = read_sample('/plant/state', data)
        except MessageError as bad:
            err, t_ns, frame_id, y = bad, bad.t_ns, bad.frame_id, None
        verdict = self.source.classify_state(frame_id, t_ns, self.pairing.last_ns)
        if verdict == FOREIGN:
            self._dropped('/plant/state', 'from another run', frame_id, t_ns)
            return
        if verdict == NEW_RUN:
            self._start_run(frame_id)
        check = self.pairing.check_state(t_ns)
        if check == DUPLICATE and self._last_output is not None:
            # The plant re-sends y_k while it waits for an answer: our answer to it was lost
            # (a reader that matched us late): send it again, the same bytes.
            self.resent += 1
            self._last_output[0].publish(self._last_output[1])
            return
        if check != OK:
            if check in (STALE, AHEAD):
                self._dropped('/plant/state', f'{check} stamp', frame_id, t_ns)
            return
        if err is not None:
            self._reject('/plant/state', err)
            if self._last_y is None:
                return
            y = self._last_y  # the last good state stands in: the lock-step goes on
        self._last_y = y
        self.pairing.add_state(t_ns, y)
        if self.external_reference:
            self.pairing.add_reference(t_ns, self._held_r)
        self._run_ready()

    def _on_reference(self, data: bytes) -> None:
        try:
            t_ns, frame_id, values = read_sample('/reference', data)
        except MessageError as err:
            if (not self.external_reference and err.frame_id is not None
                    and self.source.run_id is not None and err.frame_id != self.source.run_id):
                self.foreign_reference += 1  # another run's, malformed or not: not ours
                return
            self._reject('/reference', err)
            return  # no stand-in: the graph's reference sends each r_k once, ahead of y_k
        r = float(values[0])
        if self.external_reference:
            self._held_r = r
            return
        if self.source.run_id is not None and frame_id == self.source.run_id:
            if self.pairing.add_reference(t_ns, r):
                self._run_ready()
            elif t_ns < 2 * self.pairing.dt_ns:
                # r_0 / r_1 of a restarted plant run, ahead of its first state: keep.
                self._early.append((frame_id, t_ns, r, False))
            return
        # Another run's sample, or the run's first state is still on its way: keep a few.
        counted = self.source.run_id is not None
        self.foreign_reference += counted
        self._early.append((frame_id, t_ns, r, counted))

    def _start_run(self, frame_id: str) -> None:
        restart = self.steps > 0 or self.pairing.last_ns is not None
        self.source.adopt(frame_id)
        self.pairing.reset()
        self._last_y = None
        for writer in self._outputs:
            writer.set_frame_id(self.source.run_id or '')
        if restart:
            self.on_new_run()
            self.get_logger().info(f'new plant run {frame_id!r}: starting over from the '
                                   'initial state')
        early, self._early = list(self._early), deque(maxlen=_EARLY_REFERENCES)
        for frame, t_ns, r, counted in early:
            if frame == self.source.run_id:
                self.foreign_reference -= counted
                self.pairing.add_reference(t_ns, r)

    def _run_ready(self) -> None:
        for t_ns, y, r in self.pairing.ready():
            self.compute(t_ns, y, r)
            self.steps += 1
            self._last_t_ns = t_ns

    def _reject(self, topic: str, err: MessageError) -> None:
        self.rejected[topic] += 1
        self.get_logger().warn(f'rejected message #{self.rejected[topic]} on {topic}: {err}',
                               throttle_duration_sec=1.0)

    def _dropped(self, topic: str, why: str, frame_id: str | None, t_ns: int | None) -> None:
        stamp = 'no stamp' if t_ns is None else f'stamp {t_ns * 1e-9:.6f} s'
        self.get_logger().warn(f'{topic}: sample {why} dropped (run {frame_id!r}, {stamp}; this '
                               f'run {self.source.run_id!r})', throttle_duration_sec=1.0)

    # ---- health -----------------------------------------------------------------------
    def _period_counts(self) -> dict[str, int]:
        p = self.pairing
        return {'steps': self.steps, 'rejected': sum(self.rejected.values()),
                'foreign': self.source.foreign + self.foreign_reference, 'stale': p.stale,
                'ahead': p.ahead, 'missing': p.missing}

    def publish_status(self) -> None:
        """Publish this node's health on /diagnostics (WARN/ERROR while samples are dropped)."""
        now = self._period_counts()
        delta = {k: now[k] - self._seen[k] for k in now}
        self._seen = now
        # In real time with newest-only states a skipped state is by design, not a loss.
        lossy = not self.newest_state_only
        dropped = {k: v for k, v in delta.items()
                   if v and k in ('rejected', 'foreign', 'stale', 'ahead')
                   or (k == 'missing' and v and lossy)}
        if dropped and delta['steps'] == 0:
            level = DiagnosticStatus.ERROR
            message = 'no usable sample in the last period: ' + ', '.join(
                f'{v} {k}' for k, v in dropped.items())
        elif dropped:
            level = DiagnosticStatus.WARN
            message = 'samples dropped in the last period: ' + ', '.join(
                f'{v} {k}' for k, v in dropped.items())
        else:
            level, message = DiagnosticStatus.OK, 'running'
        p = self.pairing
        values = [('steps', self.steps), ('t_s', self._last_t_ns * 1e-9),
                  ('run_id', self.source.run_id or ''),
                  ('rejected_state', self.rejected['/plant/state']),
                  ('rejected_reference', self.rejected['/reference']),
                  ('foreign_state', self.source.foreign),
                  ('foreign_reference', self.foreign_reference),
                  ('stale_samples', p.stale), ('ahead_samples', p.ahead),
                  ('duplicate_samples', p.duplicates), ('answers_resent', self.resent),
                  ('gaps', p.gaps),
                  ('missing_samples', p.missing),
                  ('external_reference', self.external_reference),
                  ('unmatched_publishers', self.unmatched.total)] + self.status_values()
        self._diag_pub.publish(diagnostic_array(self._last_t_ns, self.get_name(), level, message,
                                                values, hardware_id=self.get_name()))
