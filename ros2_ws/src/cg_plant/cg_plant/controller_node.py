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

``ControllerNode`` subscribes /plant/state and /reference, pairs them by stamp
(``SamplePairing``), calls ``compute(t_ns, y, r)`` once per sample (the subclass calls its pure
step function there and publishes) and publishes its status on /diagnostics. A malformed input
is rejected and counted; the last good value of that input stands in for it, so the lock-step
goes on.
"""
from __future__ import annotations

from cg_plant.node_settings import SampleTimeSettings, StateInputSettings
from cg_plant.ros_messages import diagnostic_array, MessageError, read_vector
from cg_plant.ros_node import publisher_qos, subscriber_qos
from cg_plant.ros_params import SettingsParameters
from cg_plant.sample_pairing import SamplePairing
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

__all__ = ['ControllerNode']

DIAGNOSTICS_PERIOD_S = 1.0


class ControllerNode(Node):
    """Base of the baseline and MRAC nodes (see module docstring)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.sample_time = SettingsParameters(self, SampleTimeSettings())
        newest = SettingsParameters(self, StateInputSettings()).settings.newest_state_only
        self.pairing = SamplePairing()
        self.rejected = {'/plant/state': 0, '/reference': 0}
        self.steps = 0
        self._last_y: np.ndarray | None = None
        self._last_r: float | None = None
        self._last_t_ns = 0
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics',
                                               publisher_qos('/diagnostics'))
        # /plant/state without history: a restarted controller starts from the current sample;
        # newest only (real time): a controller behind skips stale states.
        # raw=True: the callbacks get the serialised bytes (cdr_vector, much cheaper to parse).
        self.create_subscription(JointState, '/plant/state', self._on_state,
                                 subscriber_qos('/plant/state', history=False,
                                                newest_only=newest),
                                 raw=True)
        self.create_subscription(JointState, '/reference', self._on_reference,
                                 subscriber_qos('/reference'), raw=True)
        self.create_timer(DIAGNOSTICS_PERIOD_S, self.publish_status)

    @property
    def dt_s(self) -> float:
        """Sample time (s)."""
        return self.sample_time.settings.dt_s

    def compute(self, t_ns: int, y: np.ndarray, r: float) -> None:
        """Step the control law for the sample stamped ``t_ns`` and publish (subclass)."""
        raise NotImplementedError

    def status_values(self) -> list[tuple[str, object]]:
        """Extra key/values of the /diagnostics status (subclass may extend)."""
        return []

    def _on_state(self, data: bytes) -> None:
        try:
            t_ns, y = read_vector('/plant/state', data)
            self._last_y = y
        except MessageError as err:
            self._reject('/plant/state', err)
            if self._last_y is None or err.t_ns is None:
                return
            t_ns, y = err.t_ns, self._last_y
        self.pairing.add_state(t_ns, y)
        self._run_ready()

    def _on_reference(self, data: bytes) -> None:
        try:
            t_ns, values = read_vector('/reference', data)
            r = self._last_r = float(values[0])
        except MessageError as err:
            self._reject('/reference', err)
            if self._last_r is None or err.t_ns is None:
                return
            t_ns, r = err.t_ns, self._last_r
        self.pairing.add_reference(t_ns, r)
        self._run_ready()

    def _run_ready(self) -> None:
        for t_ns, y, r in self.pairing.ready():
            self.compute(t_ns, y, r)
            self.steps += 1
            self._last_t_ns = t_ns

    def _reject(self, topic: str, err: MessageError) -> None:
        self.rejected[topic] += 1
        self.get_logger().warn(f'rejected message #{self.rejected[topic]} on {topic}: {err}',
                               throttle_duration_sec=1.0)

    def publish_status(self) -> None:
        """Publish this node's health on /diagnostics."""
        bad = sum(self.rejected.values())
        level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        message = f'{bad} malformed input message(s) rejected' if bad else 'running'
        values = [('steps', self.steps), ('t_s', self._last_t_ns * 1e-9),
                  ('rejected_state', self.rejected['/plant/state']),
                  ('rejected_reference', self.rejected['/reference']),
                  ('stale_samples', self.pairing.stale)] + self.status_values()
        self._diag_pub.publish(diagnostic_array(self._last_t_ns, self.get_name(), level, message,
                                                values, hardware_id=self.get_name()))
