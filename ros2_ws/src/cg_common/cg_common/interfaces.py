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
The graph's registry: its nodes, topic names, the named fields of each message and their QoS.

The one place these are written: the nodes, the supervisor, the launch file, compose.yaml, the
recorder, the analysis and the docs tables all read them from here. Every sample travels as a
stamped sensor_msgs/JointState used as a named vector: ``name`` holds the field names below and
``position`` their values (SI units), ``header.stamp`` = simulation time of the sample
(docs/node_graph.md says why a JointState).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    'ADMITTED_TOPICS', 'BEFORE', 'EARLIER_FIELDS', 'Field', 'FIELD_SPECS', 'FIELDS',
    'GRAPH_LEASE_S', 'GRAPH_NODES', 'MATCHED_KEY', 'NODE_NAMES', 'NodeInfo', 'QOS', 'TOPICS',
]


@dataclass(frozen=True)
class NodeInfo:
    """One node of the graph: its default ROS name and the executable that runs it."""

    name: str
    package: str
    executable: str
    summary: str


#: The graph's nodes by role, in start order: the recorder first (when recording), the plant
#: last (it starts the clock). The roles are the keys every tool uses (``graph.NODES`` adds the
#: exit policies, ``NODE_NAMES`` the names).
GRAPH_NODES: dict[str, NodeInfo] = {
    'recorder': NodeInfo('recorder', 'cg_recording', 'recorder', 'writes every topic to an '
                         'MCAP rosbag2 bag'),
    'reference': NodeInfo('reference', 'cg_plant', 'reference_node', 'the alpha command r(t)'),
    'baseline': NodeInfo('baseline', 'cg_baseline', 'baseline_node', 'the baseline LQ law '
                         'u_bl with integral action'),
    'mrac': NodeInfo('mrac', 'cg_mrac', 'mrac_node', 'the adaptive augmentation u_ad'),
    'plant': NodeInfo('plant', 'cg_plant', 'plant_node', 'the ADMIRE pitch plant; owns the '
                      'run and its clock'),
}

#: Topic name -> (message type, purpose).
TOPICS: dict[str, tuple[str, str]] = {
    '/plant/state': ('sensor_msgs/msg/JointState', 'sensed state y_k at t_k'),
    '/plant/applied': ('sensor_msgs/msg/JointState', 'input applied over [t_k, t_k+dt], truth'),
    '/reference': ('sensor_msgs/msg/JointState', 'alpha command r_k'),
    '/baseline/output': ('sensor_msgs/msg/JointState', 'u_bl_k and the nominal y_ref_k'),
    '/mrac/output': ('sensor_msgs/msg/JointState', 'u_ad_k, gains, model-following error'),
    '/clock': ('rosgraph_msgs/msg/Clock', 'simulation time (lock-step)'),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', 'health of every node'),
}


@dataclass(frozen=True)
class Field:
    """One named value of a topic's JointState: its ``name`` entry, SI unit and meaning."""

    name: str
    unit: str
    meaning: str
    #: What a bag recorded before the field existed (``EARLIER_FIELDS``) reads for it.
    before: float = 0.0


_GAIN_UNIT = '1/(rad^2 s); normalised: 1/s'
_ERROR_UNIT = 'rad, rad/s'

#: The interface schema: topic -> the fields of its JointState, in ``name`` order, each with
#: its unit and meaning. The README's interface table and docs/node_graph.md's field table are
#: generated from it (``cg_bringup.doc_tables``). /mrac/output carries what the active law
#: (``cg_mrac.laws.MracOutput``) applied at that sample, with the same meaning for every law; a
#: law without a gain or estimate sends 0 in its place. The gains multiply z = [alpha,
#: alpha_dot] (rad, rad/s), r (rad) and u_bl (rad) to give u_ad (rad): K_alpha, K_r and K_u are
#: rad/rad = 1, K_alphadot is rad/(rad/s) = s.
FIELD_SPECS: dict[str, tuple[Field, ...]] = {
    '/plant/state': (
        Field('alpha', 'rad', 'sensed angle of attack at t_k (y_k)'),
        Field('q', 'rad/s', 'sensed pitch rate at t_k (y_k)'),
    ),
    '/plant/applied': (
        Field('u', 'rad', 'elevator command applied over [t_k, t_k+dt]: after the elevator '
              'limits, before the optional input delay and servo'),
        Field('u_bl', 'rad', "the baseline's part of u"),
        Field('u_ad', 'rad', "the MRAC's part of u (0 while mrac_ok is 0)"),
        Field('alpha_true', 'rad', 'true angle of attack at t_k (x_k)'),
        Field('q_true', 'rad/s', 'true pitch rate at t_k (x_k)'),
        Field('cg_s', '0 fwd .. 1 aft', 'c.g. position over the sample'),
        Field('mrac_ok', '0/1', 'u_ad came from the MRAC'),
        Field('elevator', 'rad', 'what an elevator position sensor reads at t_{k+1}: the '
              "servo's deflection when the servo is on, else u; the input-aware laws take it "
              'as u_{k-1}'),
        Field('mrac_engaged', '0/1', "the MRAC's /mrac/output engaged flag of the u_ad applied "
              '(1 engaged; 0 disengaged or fading out, or mrac_ok 0: the MRAC lost)',
              before=1.0),
    ),
    '/reference': (
        Field('r', 'rad', 'alpha command r_k'),
    ),
    '/baseline/output': (
        Field('u_bl', 'rad', 'baseline LQ command u_bl_k'),
        Field('y_ref', 'rad', 'nominal alpha y_ref_k the integral action tracks'),
        Field('integral', 'rad s', 'integral of the alpha error y - y_ref'),
    ),
    '/mrac/output': (
        Field('u_ad', 'rad', 'adaptive augmentation u_ad_k'),
        Field('K_alpha', '1', 'adaptive gain on alpha (K_z[0])'),
        Field('K_alphadot', 's', 'adaptive gain on alpha_dot (K_z[1])'),
        Field('K_r', '1', 'adaptive gain on r'),
        Field('e_alpha', 'rad', 'model-following error e = z - z_m, alpha part'),
        Field('e_alphadot', 'rad/s', 'model-following error, alpha_dot part'),
        Field('e_norm', _ERROR_UNIT, '|e|'),
        Field('in_deadzone', '0/1', 'e_dz <= dead_zone: no adaptation at this sample'),
        Field('projecting', '0/1', 'a projection bound acted'),
        Field('gain_z', _GAIN_UNIT, 'adaptation gain of the K_z update: gamma_z, or gamma_n '
              'for the normalised laws (the rate then divided by m^2)'),
        Field('gain_r', _GAIN_UNIT, 'adaptation gain of the K_r update: gamma_r, or gamma_n; '
              '0 for the laws without K_r (alpha_only, integral and their normalised forms)'),
        Field('dead_zone', _ERROR_UNIT, 'the level the dead-zone test compares e_dz with: '
              'epsilon, or epsilon_n m + floor for the normalised laws (m of that sample)'),
        Field('adapting', '0/1', 'the gains adapt: adaptation_enabled and engaged (0: gains '
              'held)'),
        Field('e_dz', _ERROR_UNIT, 'the error norm the dead-zone test takes: |e|, or '
              'sqrt(e-bar^T P-bar e-bar) with error_model integral, of the low-passed error '
              'when adapt_filter_tau_s > 0'),
        Field('K_u', '1', "the composite law's gain on u_bl"),
        Field('a21_hat', '1/s^2', "the composite law's estimate of a21 (moment row, delta "
              'form)'),
        Field('a22_hat', '1/s', "the composite law's estimate of a22 (moment row, delta form)"),
        Field('b2_hat', '1/s^2', "the composite law's estimate of b2 (moment row, delta form)"),
        Field('change', '0/1', 'the composite law is relearning after a change'),
        Field('engaged', '0/1', 'the augmentation is engaged (the MRAC lifecycle node is '
              'active); 0: disengaged, u_ad fading out to 0 over disengage_time_s, the gains '
              'held', before=1.0),
    ),
}
#: Topic -> the ``name`` entries of its JointState, in order (the names of ``FIELD_SPECS``).
FIELDS: dict[str, tuple[str, ...]] = {
    topic: tuple(f.name for f in fields) for topic, fields in FIELD_SPECS.items()}
#: The field lists before fields were appended (bags recorded then are read, the newer fields
#: taken as their ``Field.before``): /plant/applied without ``elevator`` and without
#: ``mrac_engaged``, /mrac/output without ``e_dz`` .. ``change`` and without ``engaged``.
EARLIER_FIELDS: dict[str, tuple[tuple[str, ...], ...]] = {
    '/plant/applied': (FIELDS['/plant/applied'][:7], FIELDS['/plant/applied'][:8]),
    '/mrac/output': (FIELDS['/mrac/output'][:13], FIELDS['/mrac/output'][:19]),
}
#: Topic -> what each field reads in a bag recorded before it existed (``Field.before``).
BEFORE: dict[str, tuple[float, ...]] = {
    topic: tuple(f.before for f in fields) for topic, fields in FIELD_SPECS.items()}

#: QoS of the graph's topics: (reliability, durability, depth), one entry per topic, chosen for
#: what the topic carries. Every topic here is per-step data or periodic health, not latched
#: state: publishers are reliable + VOLATILE, so a subscriber that joins (``ros2 topic echo``,
#: a restarted controller) gets the next sample, never a replay of old ones, and any subscriber
#: a user writes (default QoS: reliable, volatile, depth 10) matches. Reliable, because the
#: lock-step advances only on received samples and a bag must be complete; depth 1000 is the
#: writer's history that a slow reliable reader (the recorder) may fall behind by without loss.
#: Subscriptions request reliable + volatile. A recorder must therefore subscribe before step 0:
#: the plant waits for every node in its ``wait_for`` (and for a node named ``recorder`` that is
#: on the graph when it starts). /diagnostics uses the ROS default depth for health messages.
QOS: dict[str, tuple[str, str, int]] = {
    '/plant/state': ('reliable', 'volatile', 1000),
    '/plant/applied': ('reliable', 'volatile', 1000),
    '/reference': ('reliable', 'volatile', 1000),
    '/baseline/output': ('reliable', 'volatile', 1000),
    '/mrac/output': ('reliable', 'volatile', 1000),
    '/clock': ('reliable', 'volatile', 1000),
    '/diagnostics': ('reliable', 'volatile', 100),
}

#: Admission to the loop: every publisher of a per-step topic of the graph offers a liveliness
#: lease of ``GRAPH_LEASE_S`` (AUTOMATIC liveliness, asserted by DDS itself: no cost per sample),
#: and the graph's own subscriptions of these topics request it. DDS matches a writer with a
#: reader only if it offers a lease no longer than requested; ROS's default QoS (``ros2 topic
#: pub``, a user's node) offers an infinite one, so DDS never matches such a publisher with the
#: loop: its samples (a flood, a 20 MB message) are never sent to the graph's nodes and cost them
#: nothing. The nodes count and report the publishers they did not match (docs/faults.md,
#: "hostile and odd inputs"). The recorder, ``ros2 topic echo`` and your own subscribers request
#: no lease and take every publisher; with ``external_reference`` the controllers take /reference
#: from any publisher. rclpy 7.1.6 has no content-filtered subscriptions and its message info no
#: publisher GID, and DDS + rclpy spend time on every received sample before any callback
#: (docs/faults.md, bench/flood_cost.py): not matching is the one way to keep a neighbour's
#: samples from costing the loop.
GRAPH_LEASE_S = 86400
#: The topics whose graph subscriptions request ``GRAPH_LEASE_S``: the per-step named vectors.
ADMITTED_TOPICS = ('/plant/state', '/plant/applied', '/reference', '/baseline/output',
                   '/mrac/output')

#: Start handshake of volatile topics: a node the plant waits for (``wait_for``, a recorder)
#: may publish a DiagnosticStatus named after itself with a key ``MATCHED_KEY + topic`` per
#: topic it subscribes, valued the number of publishers its subscription has matched. A late
#: match would lose the first samples of a volatile topic; the plant starts only when every
#: listed per-step topic of the run shows >= 1 (the recorder always reports it).
MATCHED_KEY = 'matched:'

#: Role -> default node name (``ros2 param set /mrac ...``).
NODE_NAMES: dict[str, str] = {role: node.name for role, node in GRAPH_NODES.items()}
