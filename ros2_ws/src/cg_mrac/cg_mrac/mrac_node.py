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
The MRAC augmentor node: /plant/state + /reference -> /mrac/output (u_ad, gains, error).

Calls ``make_law(law, MracSettings).step`` once per sample, exactly as ``cg_sim.simulator``
does. Every MracSettings field is a live parameter (``ros2 param set /mrac gamma_z 2.0`` acts from
the next sample; the law's active adaptation gains, its dead zone and the adaptation flag travel
in every /mrac/output sample as ``gain_z``, ``gain_r``, ``dead_zone``, ``adapting``, copied from
``MracOutput``), ``law`` is read-only. Services: ``~/reset_gains`` (std_srvs/Trigger) zeroes the
law's gains (``AdaptiveLaw.gain_names``: K_z and K_r, K_z and K_i, or K_z; the reply names them);
``~/set_adaptation`` (std_srvs/SetBool) sets ``adaptation_enabled``.

An input-aware law (``uses_input``: ``normalised_nominal``, ``composite``) also needs u_{k-1}, the
elevator of the previous sample (/plant/applied ``elevator``: the servo's deflection, else the
command): the node subscribes /plant/applied and answers y_k
once the applied record stamped t_{k-1} of its run is in (the plant publishes it right after
y_k), so graph and ``simulate()`` give the same numbers. It waits only when it answered y_{k-1}
itself (then that record is certain to come); otherwise (first state seen mid-run, a state
skipped in real time) and when a newer state or record shows the one awaited was missed, it
uses the newest applied u it has (0 before any) and counts it (``u_prev_missing``).

An MRAC that joins a run under way (its first sample is not the run's first: respawned after a
crash, started late) starts its reference model from the sensed state (``start_from``), so the
error starts at zero instead of at the size of the command, and the fresh gains do not kick.

No NaN leaves the node: when a step leaves the law's state non-finite (gains overflowed by an
absurd input or setting), the gains are reset to zero (the whole law if its reference model went
too), logged as ERROR, counted (``nonfinite_resets`` on /diagnostics); a sample whose own values
are not finite goes out with u_ad = 0 and the non-finite entries as 0.
"""
from __future__ import annotations

from collections import deque
import dataclasses
import math

from cg_common.controller_node import ControllerNode
from cg_common.interfaces import FIELDS, NODE_NAMES
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample
from cg_common.ros_node import publisher_qos, run, subscriber_qos
from cg_common.ros_params import SettingsParameters
from cg_mrac.laws import law_settings, make_law
from cg_mrac.laws import MracNodeSettings
from cg_mrac.settings import MracSettings
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

__all__ = ['MracNode', 'main']

#: Where /plant/applied holds the elevator the input-aware laws take as u_prev (the servo's
#: deflection, else the command).
_ELEVATOR = FIELDS['/plant/applied'].index('elevator')


class MracNode(ControllerNode):
    """Robust MRAC as a lock-step node with live gains and adaptation services."""

    def __init__(self) -> None:
        super().__init__(NODE_NAMES['mrac'])
        self.node_params = SettingsParameters(self, MracNodeSettings())
        # a law with its own tuning (LAWS[law].tuning) declares it as its defaults
        self.params = SettingsParameters(self, law_settings(self.node_params.settings.law),
                                         self._on_change)
        self.law = make_law(self.node_params.settings.law, self.params.settings)
        self._out = self.output('/mrac/output')
        self._pub = self.create_publisher(JointState, '/mrac/output',
                                          publisher_qos('/mrac/output'))
        # input-aware laws: u applied over each sample, by stamp (this run's records only)
        self._applied: dict[int, float] = {}  # the newest 32-64 records
        self._pending: deque = deque()
        self._answered_ns: int | None = None
        self.u_prev_missing = 0
        self.nonfinite_resets = 0
        self.rejected['/plant/applied'] = 0
        if self.law.uses_input:
            self.create_subscription(JointState, '/plant/applied', self._on_applied,
                                     subscriber_qos('/plant/applied'), raw=True,
                                     event_callbacks=self.unmatched.callbacks('/plant/applied'))
        self.create_service(Trigger, '~/reset_gains', self._reset_gains)
        self.create_service(SetBool, '~/set_adaptation', self._set_adaptation)
        self.get_logger().info(f'mrac ready: law {self.law.name!r}, {self.params.settings}')

    def compute(self, t_ns: int, y: np.ndarray, r: float) -> None:
        """u_ad for the sample stamped ``t_ns``; the gains then adapt."""
        if not self.law.uses_input:
            self._answer(t_ns, y, r, 0.0)
            return
        while self._pending:  # a newer state: the record awaited for the older one was missed
            self._answer(*self._pending.popleft(), self._fallback_u())
        self._pending.append((t_ns, y, r))
        self._drain()

    def _on_applied(self, data: bytes) -> None:
        try:
            t_ns, frame_id, values = read_sample('/plant/applied', data)
        except MessageError as err:
            self._reject('/plant/applied', err)
            return
        if self.source.run_id is None or frame_id != self.source.run_id:
            return
        self._applied[t_ns] = float(values[_ELEVATOR])
        if len(self._applied) > 64:  # only the newest few are ever needed
            for old in sorted(self._applied)[:-32]:
                del self._applied[old]
        self._drain()

    def _fallback_u(self) -> float:
        self.u_prev_missing += 1
        self.get_logger().warn(f'u_prev_missing: no /plant/applied record before the state '
                               f'after t = {self._last_t_ns * 1e-9:.3f} s; using the newest '
                               f'applied u ({self.u_prev_missing} so far)',
                               throttle_duration_sec=1.0)
        return self._applied[max(self._applied)] if self._applied else 0.0

    def _drain(self) -> None:
        dt_ns = self.sample_time.settings.dt_ns
        while self._pending:
            t_ns, y, r = self._pending[0]
            want = t_ns - dt_ns
            if t_ns == 0:
                u_prev = 0.0  # the plant starts at rest with no input applied
            elif want in self._applied:
                u_prev = self._applied[want]
            elif self._answered_ns == want and max(self._applied, default=-1) < t_ns:
                return  # the record of our own last answer is on its way
            else:
                u_prev = self._fallback_u()
            self._pending.popleft()
            self._answer(t_ns, y, r, u_prev)

    def _answer(self, t_ns: int, y: np.ndarray, r: float, u_prev: float) -> None:
        cfg = self.law.settings
        if self._answered_ns is None and t_ns > 0:
            # Joining a run under way (respawned, started late): a reference model at rest
            # while alpha holds the command would make the error, and u_ad, kick.
            self.law.start_from(y, r, self.dt_s, u_prev)
            self.get_logger().info(f'joined the run at t = {t_ns * 1e-9:.3f} s: the reference '
                                   'model starts from the sensed state')
        resets_before = self.law.core.nonfinite_resets
        out = self.law.step(y, r, self.dt_s, u_prev)
        self._answered_ns = t_ns
        values = (out.u_ad, out.K_z[0], out.K_z[1], out.K_r, out.e[0], out.e[1], out.e_norm,
                  float(out.in_deadzone), float(out.projecting), out.gain_z, out.gain_r,
                  out.dead_zone, float(cfg.adaptation_enabled), out.e_dz, out.K_u, *out.estimate,
                  float(out.change))
        guarded = self.law.core.nonfinite_resets != resets_before  # the law's own guard fired
        finite = all(math.isfinite(v) for v in values)
        if guarded or not (finite and self._state_finite()):
            values = self._reset_nonfinite(t_ns, values, finite)
        self.publish_output(self._pub, self._out.fill(t_ns, values))

    def _state_finite(self) -> bool:
        """Return True when every number of the law's state is finite."""
        state = self.law.state
        return all(np.isfinite(np.asarray(getattr(state, f.name), dtype=float)).all()
                   for f in dataclasses.fields(state) if getattr(state, f.name) is not None)

    def _reset_nonfinite(self, t_ns: int, values: tuple, finite: bool) -> tuple:
        """Reset a law whose state went non-finite; return the sample's values, all finite."""
        if finite and self._state_finite():  # the law's own guard reset its gains already
            what = 'a gain turned non-finite: the gains and the estimate started over'
        else:
            zeroed = self.law.reset_gains()
            # non-finite outputs or reference model: the filters may hold it too, start over
            restarted = not (finite and self._state_finite())
            if restarted:
                self.law.reset()
            what = ('the law started over' if restarted
                    else f"{' and '.join(zeroed)} reset to zero")
        self.nonfinite_resets += 1
        message = (f'non-finite law state after the sample at t = {t_ns * 1e-9:.3f} s: {what} '
                   f'({self.nonfinite_resets} so far)'
                   + ('' if finite else '; this sample goes out with u_ad = 0'))
        self.get_logger().error(message)
        self._diag_pub.publish(diagnostic_array(t_ns, 'mrac', DiagnosticStatus.ERROR, message,
                                                self.status_values(), hardware_id='mrac'))
        if finite:
            return values
        return (0.0,) + tuple(v if math.isfinite(v) else 0.0 for v in values[1:])

    def on_new_run(self) -> None:
        """Start the law over from its initial state (zero gains, z_m = 0): a new plant run."""
        self.law = make_law(self.node_params.settings.law, self.law.settings)
        self._applied.clear()
        self._pending.clear()
        self._answered_ns = None

    def _on_change(self, settings: MracSettings, changed: frozenset) -> None:
        self.law.update_settings(**{name: getattr(settings, name) for name in changed})
        text = ', '.join(f'{n} = {getattr(settings, n)}' for n in sorted(changed))
        self.get_logger().info(f'{text} from the sample after t = {self._last_t_ns * 1e-9:.3f} s')
        self._publish_settings(f'retuned: {text}')

    def _publish_settings(self, message: str) -> None:
        values = [(f'active.{n}', getattr(self.law.settings, n))
                  for n in self.params.names]
        self._diag_pub.publish(diagnostic_array(self._last_t_ns, 'mrac', DiagnosticStatus.OK,
                                                message, values, hardware_id='mrac'))

    def _reset_gains(self, request: Trigger.Request, response: Trigger.Response):
        zeroed = self.law.reset_gains()
        response.success = True
        response.message = (f"{' and '.join(zeroed)} zeroed after "
                            f't = {self._last_t_ns * 1e-9:.3f} s')
        self.get_logger().info(response.message)
        self._publish_settings('gains reset')
        return response

    def _set_adaptation(self, request: SetBool.Request, response: SetBool.Response):
        result = self.set_parameters([Parameter('adaptation_enabled', Parameter.Type.BOOL,
                                                bool(request.data))])[0]
        response.success = result.successful
        response.message = (f"adaptation {'enabled' if request.data else 'disabled'}"
                            if result.successful else result.reason)
        return response

    def status_values(self) -> list[tuple[str, object]]:
        """Add the gains and the adaptation state to the status."""
        st = self.law.state
        est = ([('K_u', st.K_u)] + list(zip(('a21_hat', 'a22_hat', 'b2_hat'), st.estimate))
               if self.law.composite else [])
        return [('law', self.law.name), ('K_alpha', float(st.K_z[0])),
                ('K_alphadot', float(st.K_z[1])), ('K_r', float(st.K_r))] + est + [
                ('adaptation_enabled', self.law.settings.adaptation_enabled),
                ('nonfinite_resets', self.nonfinite_resets)] + (
                    [('u_prev_missing', self.u_prev_missing)] if self.law.uses_input else [])


def main(args: list[str] | None = None) -> None:
    """Entry point ``mrac_node``."""
    raise SystemExit(run(MracNode, args))


if __name__ == '__main__':
    main()
