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
The reference (pilot command) node: publishes r on /reference, ahead of the plant.

r is a pure function of time (``reference_value(ReferenceSettings, t_ns)``), so on seeing the
state stamped t_k the node publishes r for every stamp up to t_k + W dt_ns not sent yet
(W = ``ahead_samples``, default 1; r for t_k first if it has not sent it yet): the controllers
hold r_{k+1} ... r_{k+W} before y_{k+1} arrives, so the critical path is plant -> controllers ->
plant, and with W > 1 a late reference node costs no step. Every ReferenceSettings field is a
live parameter; a change acts from the first stamp not yet published (logged with that stamp,
and on /diagnostics as ``changed_from_t_s``): with W samples ahead, up to W samples after the
state the node last saw.

The samples carry the run id (``cg_common.run_source``): configured, or adopted from the plant's
first /plant/state; states of another run are counted and ignored, a new plant run (stamp 0
again) starts the reference over.
"""
from __future__ import annotations

from cg_common.interfaces import NODE_NAMES
from cg_common.node_settings import RunIdSettings, SampleTimeSettings
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample, VectorWriter
from cg_common.ros_node import (publisher_qos, run, RunHooks, subscriber_qos,
                                UnmatchedPublishers)
from cg_common.ros_params import SettingsParameters
from cg_common.run_source import FOREIGN, NEW_RUN, RunSource
from cg_common.sample_pairing import DUPLICATE, OK, SamplePairing
from cg_plant.node_settings import ReferenceNodeSettings
from cg_plant.reference import reference_value, ReferenceSettings
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState

__all__ = ['ReferenceNode', 'main']


class ReferenceNode(Node, RunHooks):
    """Publishes r(t_k) stamped t_k, driven by /plant/state."""

    def __init__(self) -> None:
        super().__init__(NODE_NAMES['reference'])
        self.params = SettingsParameters(self, ReferenceSettings(), self._on_change)
        self.sample_time = SettingsParameters(self, SampleTimeSettings())
        self.ahead = SettingsParameters(self, ReferenceNodeSettings()).settings.ahead_samples
        self._changed_from_ns: int | None = None
        self.source = RunSource(SettingsParameters(self, RunIdSettings()).settings.run_id)
        self._next_ns = 0  # first stamp not yet published
        self._sent: dict[int, bytes] = {}  # the newest W + 1 samples, re-sent on request
        # The stamp checks of the controllers: a far-ahead stamp must not move r on.
        self._stamps = SamplePairing(self.sample_time.settings.dt_ns)
        self._out = VectorWriter('/reference', self.source.run_id or '')
        self._pub = self.create_publisher(JointState, '/reference', publisher_qos('/reference'))
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               publisher_qos('/diagnostics'))
        self.unmatched = UnmatchedPublishers(self)  # publishers not of this graph: not matched
        self.create_subscription(JointState, '/plant/state', self._on_state,
                                 subscriber_qos('/plant/state'), raw=True,
                                 event_callbacks=self.unmatched.callbacks('/plant/state'))
        self.create_timer(1.0, self._publish_status)
        self.get_logger().info(f'reference ready: {self.params.settings}')

    def _publish_r(self, t_ns: int) -> None:
        r = reference_value(self.params.settings, t_ns)
        data = self._out.fill(t_ns, (r,))
        self._pub.publish(data)
        self._next_ns = t_ns + 1
        self._sent[t_ns] = data
        while len(self._sent) > self.ahead + 1:
            self._sent.pop(min(self._sent))

    def _on_state(self, data: bytes) -> None:
        try:
            t_ns, frame_id, _ = read_sample('/plant/state', data)
        except MessageError as err:  # r depends on t alone: the stamp of a bad state will do
            t_ns, frame_id = err.t_ns, err.frame_id
            if t_ns is None:
                self.get_logger().warn(f'/plant/state: message without a valid stamp skipped '
                                       f'({len(data)} bytes): {err}', throttle_duration_sec=1.0)
                return
        verdict = self.source.classify_state(frame_id, t_ns, self._stamps.last_ns)
        if verdict == FOREIGN:
            self.get_logger().warn(f'/plant/state of another run ({frame_id!r}) ignored',
                                   throttle_duration_sec=1.0)
            return
        if verdict == NEW_RUN:
            self.source.adopt(frame_id)
            self._out.set_frame_id(self.source.run_id or '')
            self._next_ns = 0
            self._sent.clear()
            self._stamps.reset()
            self.get_logger().info(f'run {self.source.run_id!r}: reference from t = 0')
        check = self._stamps.check_state(t_ns)
        if check == DUPLICATE:
            # The plant re-sends y_k while it waits: r_k ... r_k+W may have been lost on their
            # way to a controller that matched us late (a respawned reference): send them again.
            for stamp in sorted(self._sent):  # the same bytes again
                if stamp >= t_ns:
                    self._pub.publish(self._sent[stamp])
            return
        if check != OK:
            return  # stale, or a stamp far ahead: nothing moves
        self._stamps.release(t_ns)
        dt_ns = self.sample_time.settings.dt_ns
        # the stamps t_k ... t_k + W dt_ns not sent yet (after a respawn: from t_k on)
        first = t_ns if t_ns >= self._next_ns else t_ns + dt_ns * (
            (self._next_ns - t_ns + dt_ns - 1) // dt_ns)
        for stamp in range(first, t_ns + self.ahead * dt_ns + 1, dt_ns):
            self._publish_r(stamp)

    def _on_change(self, settings: ReferenceSettings, changed: frozenset) -> None:
        # the next stamp to publish: the one after the newest sent (0 before any)
        start = self._next_ns - 1 + self.sample_time.settings.dt_ns if self._next_ns else 0
        self._changed_from_ns = start
        self.get_logger().info(f'reference now {settings} from t = {start * 1e-9:.9f} s '
                               f'(stamp {start} ns, the first sample not yet published)')

    def _publish_status(self) -> None:
        last = max(self._next_ns - 1, 0)
        self._diag_pub.publish(diagnostic_array(
            last, 'reference', DiagnosticStatus.OK, 'running',
            [('t_s', last * 1e-9), ('profile', self.params.settings.profile),
             ('run_id', self.source.run_id or ''), ('foreign_state', self.source.foreign),
             ('ahead_samples', self._stamps.ahead), ('stale_samples', self._stamps.stale),
             ('published_ahead', self.ahead),
             ('unmatched_publishers', self.unmatched.total),
             ('changed_from_t_s', '' if self._changed_from_ns is None
              else self._changed_from_ns * 1e-9)],
            hardware_id='reference'))


def main(args: list[str] | None = None) -> None:
    """Entry point ``reference_node``."""
    raise SystemExit(run(ReferenceNode, args))


if __name__ == '__main__':
    main()
