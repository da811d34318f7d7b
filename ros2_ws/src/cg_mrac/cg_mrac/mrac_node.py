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

A managed (lifecycle) node, as ros2_control's controllers are (docs/node_graph.md, "Engage and
disengage"): unconfigured it answers nothing; ``configure`` builds the law from the parameters
(a refused combination leaves it unconfigured, with the reason logged); ``activate`` engages
the augmentation and ``deactivate`` disengages it (``cg_mrac.engagement``: u_ad fades in over
``engage_time_s`` from the sensed state, or out to exactly 0 over ``disengage_time_s`` with the
gains held), and inactive it goes on answering every state with u_ad = 0 and ``engaged`` = 0,
so the plant never sees it lost; ``cleanup`` drops the law; ``shutdown`` ends the process with
exit code 0. ``autostart`` (default true) configures and activates it at start.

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
from cg_common.errors import ParameterError
from cg_common.interfaces import FIELDS, NODE_NAMES
from cg_common.ros_messages import diagnostic_array, MessageError, read_sample
from cg_common.ros_node import publisher_qos, run, subscriber_qos
from cg_common.ros_params import SettingsParameters
from cg_mrac.engagement import Engagement
from cg_mrac.laws import AdaptiveLaw, law_settings, LAWS, make_law, MracNodeSettings
from cg_mrac.settings import MracSettings
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

__all__ = ['MracNode', 'main']

#: Where /plant/applied holds the elevator the input-aware laws take as u_prev (the servo's
#: deflection, else the command).
_ELEVATOR = FIELDS['/plant/applied'].index('elevator')


class MracNode(ControllerNode, LifecycleNodeMixin):
    """Robust MRAC as a managed lock-step node: live gains, engage / disengage, services."""

    def __init__(self) -> None:
        super().__init__(NODE_NAMES['mrac'])
        LifecycleNodeMixin.__init__(self)  # rclpy's Node.__init__ does not chain to it
        self.node_params = SettingsParameters(self, MracNodeSettings())
        # a law with its own tuning (LAWS[law].tuning) declares it as its defaults
        self.params = SettingsParameters(self, law_settings(self.node_params.settings.law),
                                         self._on_change)
        #: The law and its engagement: None until configured (and after cleanup).
        self.law: AdaptiveLaw | None = None
        self.engagement: Engagement | None = None
        self._engage_next = False  # activated mid-run: engage at the next sample (its y)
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
        self._uses_input = LAWS[self.node_params.settings.law].uses_input
        if self._uses_input:
            self.create_subscription(JointState, '/plant/applied', self._on_applied,
                                     subscriber_qos('/plant/applied'), raw=True,
                                     event_callbacks=self.unmatched.callbacks('/plant/applied'))
        self.create_service(Trigger, '~/reset_gains', self._reset_gains)
        self.create_service(SetBool, '~/set_adaptation', self._set_adaptation)
        self.get_logger().info(f'mrac ready: law {self.node_params.settings.law!r} '
                               '(unconfigured)')

    # ---- lifecycle (rclpy.lifecycle): configure builds the law, activate engages ---------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the law from the parameters; a refused combination leaves it unconfigured."""
        try:
            law = make_law(self.node_params.settings.law, self.params.settings)
        except ParameterError as err:
            self.get_logger().error(f'configure refused: {err}')
            return TransitionCallbackReturn.FAILURE
        self.law, self.engagement = law, Engagement(law, engaged=False)
        self.get_logger().info(f'configured: law {law.name!r}, {self.params.settings}; '
                               'disengaged (u_ad = 0) until activated')
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Engage: at once before the run's first answer, else at the next sample (fade in)."""
        if self._answered_ns is None:
            self.engagement = Engagement(self.law, engaged=True)
            self.get_logger().info('activated: engaged')
        else:
            self._engage_next = True
            self.get_logger().info(f'activated: engaging after t = {self._last_t_ns * 1e-9:.3f} '
                                   f's, u_ad fading in over {self.law.settings.engage_time_s} s')
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Disengage: the gains are held, u_ad fades out to 0; the node keeps answering."""
        self._engage_next = False
        self.engagement.disengage()
        self.get_logger().info(f'deactivated: disengaged after t = {self._last_t_ns * 1e-9:.3f} '
                               f's, u_ad fading out over {self.law.settings.disengage_time_s} s')
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Drop the law: the node answers no more (the plant flies on u_bl, 'mrac lost')."""
        self.law = self.engagement = None
        self._pending.clear()
        self.get_logger().info('cleaned up: unconfigured, not answering')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """End the process with exit code 0 (``RunHooks.exit_code``)."""
        self.law = self.engagement = None
        self.exit_code = 0
        self.get_logger().info('shut down')
        return TransitionCallbackReturn.SUCCESS

    # ---- samples --------------------------------------------------------------------------
    def compute(self, t_ns: int, y: np.ndarray, r: float) -> None:
        """u_ad for the sample stamped ``t_ns``; the gains then adapt (unconfigured: no answer)."""
        if self.law is None:
            return
        if not self._uses_input:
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
        if self._engage_next:
            self._engage_next = False
            self.engagement.engage(y, r, self.dt_s, u_prev)
        elif self._answered_ns is None and t_ns > 0:
            # Joining a run under way (respawned, started late): an engage, without a kick.
            self.engagement.join(y, r, self.dt_s, u_prev)
            self.get_logger().info(f'joined the run at t = {t_ns * 1e-9:.3f} s: the reference '
                                   'model starts from the sensed state'
                                   + (f', u_ad fading in over {cfg.engage_time_s} s'
                                      if self.engagement.engaged else ''))
        resets_before = self.law.core.nonfinite_resets
        out = self.law.step(y, r, self.dt_s, u_prev)
        self._answered_ns = t_ns
        u_ad = self.engagement.apply(out.u_ad, self.dt_s)  # faded while (dis)engaging
        values = (u_ad, out.K_z[0], out.K_z[1], out.K_r, out.e[0], out.e[1], out.e_norm,
                  float(out.in_deadzone), float(out.projecting), out.gain_z, out.gain_r,
                  out.dead_zone, float(cfg.adaptation_enabled and self.engagement.engaged),
                  out.e_dz, out.K_u, *out.estimate, float(out.change),
                  float(self.engagement.engaged))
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
        if self.law is not None:
            engaged = self.engagement.engaged or self._engage_next
            self.law = make_law(self.node_params.settings.law, self.law.settings)
            self.engagement = Engagement(self.law, engaged=engaged)
            self._engage_next = False
        self._applied.clear()
        self._pending.clear()
        self._answered_ns = None

    def _on_change(self, settings: MracSettings, changed: frozenset) -> None:
        if self.law is not None:  # unconfigured: configure takes the parameters as they are
            self.law.update_settings(**{name: getattr(settings, name) for name in changed})
        text = ', '.join(f'{n} = {getattr(settings, n)}' for n in sorted(changed))
        self.get_logger().info(f'{text} from the sample after t = {self._last_t_ns * 1e-9:.3f} s')
        self._publish_settings(f'retuned: {text}')

    def _publish_settings(self, message: str) -> None:
        active = self.law.settings if self.law is not None else self.params.settings
        values = [(f'active.{n}', getattr(active, n)) for n in self.params.names]
        self._diag_pub.publish(diagnostic_array(self._last_t_ns, 'mrac', DiagnosticStatus.OK,
                                                message, values, hardware_id='mrac'))

    def _reset_gains(self, request: Trigger.Request, response: Trigger.Response):
        if self.law is None:
            response.success = False
            response.message = ('refused: the MRAC is unconfigured (no law, no gains); '
                                'ros2 lifecycle set /mrac configure')
            return response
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
        if result.successful and (self.engagement is None or not self.engagement.engaged):
            response.message += ' (the gains are held until the MRAC is engaged: activate)'
        return response

    def status_values(self) -> list[tuple[str, object]]:
        """Add the lifecycle state, the gains and the adaptation state to the status."""
        if self.law is None:
            return [('law', self.node_params.settings.law), ('lifecycle', 'unconfigured'),
                    ('engaged', False)]
        st = self.law.state
        head = [('lifecycle', 'active' if self.engagement.engaged or self._engage_next
                 else 'inactive'), ('engaged', self.engagement.engaged)]
        est = ([('K_u', st.K_u)] + list(zip(('a21_hat', 'a22_hat', 'b2_hat'), st.estimate))
               if self.law.composite else [])
        gains = [('K_alpha', float(st.K_z[0])), ('K_alphadot', float(st.K_z[1])),
                 ('K_r', float(st.K_r))]
        return [('law', self.law.name)] + head + gains + est + [
            ('adaptation_enabled', self.law.settings.adaptation_enabled),
            ('nonfinite_resets', self.nonfinite_resets)] + (
                [('u_prev_missing', self.u_prev_missing)] if self.law.uses_input else [])


def _started() -> MracNode:
    """
    Create the node and take it through configure and (``autostart``) activate.

    At start a refused configuration is bad parameters (exit code 2, one line), as for any node.
    """
    node = MracNode()
    try:
        node.trigger_configure()
        if node.law is None:
            raise ParameterError(f'mrac: configure refused (see the log above); law '
                                 f'{node.node_params.settings.law!r}')
        if node.node_params.settings.autostart:
            node.trigger_activate()
    except BaseException:
        node.destroy_node()
        raise
    return node


def main(args: list[str] | None = None) -> None:
    """Entry point ``mrac_node``."""
    raise SystemExit(run(_started, args))


if __name__ == '__main__':
    main()
