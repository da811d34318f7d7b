"""
Synthetic graph bags for the analysis and replay tests: real MCAP files written by BagWriter.

``joint_state`` serializes with rosbags (independent of the project's encoder). ``write_run_bag``
writes an in-process simulation as the graph would record it (every graph topic, one message per
topic and sample, header.frame_id = the run id), optionally with MRAC fallback intervals (the
plant applies u_ad = 0 with mrac_ok = 0 and there is no /mrac/output) and with duplicate-stamped
samples of another graph on some topic, optionally with older /mrac/output field names, and with
/parameter_events messages (``parameter_event``: a node's declaration or a live change, serialized
by rosbags).
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from cg_common.interfaces import FIELDS
from cg_recording.bag_writer import BagWriter, OfferedQos
from cg_sim.simulator import SimResult
import numpy as np
from rosbags.typesys import get_typestore, Stores

TS = get_typestore(Stores.ROS2_JAZZY)
JS = 'sensor_msgs/msg/JointState'
PE = 'rcl_interfaces/msg/ParameterEvent'


def joint_state(t_ns: int, names, values, frame_id: str = '') -> bytes:
    """CDR of a JointState, serialized by rosbags."""
    T = TS.types
    msg = T[JS](header=T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=t_ns // 10 ** 9, nanosec=t_ns % 10 ** 9),
        frame_id=frame_id), name=list(names), position=np.asarray(values, dtype=float),
        velocity=np.array([], dtype=float), effort=np.array([], dtype=float))
    return bytes(TS.serialize_cdr(msg, JS))


def parameter_event(node: str, values: dict, *, declared: bool = True, t_ns: int = 0) -> bytes:
    """CDR of a ParameterEvent of ``node`` with ``values`` (str or float): new or changed."""
    T = TS.types
    empty = {'bool_value': False, 'integer_value': 0, 'string_value': '', 'double_value': 0.0,
             'byte_array_value': np.array([], dtype=np.uint8),
             'bool_array_value': np.array([], dtype=bool),
             'integer_array_value': np.array([], dtype=np.int64),
             'double_array_value': np.array([], dtype=float), 'string_array_value': []}

    def value(v):
        field = {'type': 4, 'string_value': v} if isinstance(v, str) else \
            {'type': 3, 'double_value': float(v)}
        return T['rcl_interfaces/msg/ParameterValue'](**{**empty, **field})

    params = [T['rcl_interfaces/msg/Parameter'](name=name, value=value(v))
              for name, v in values.items()]
    msg = T[PE](stamp=T['builtin_interfaces/msg/Time'](sec=t_ns // 10 ** 9,
                                                       nanosec=t_ns % 10 ** 9),
                node='/' + node, new_parameters=params if declared else [],
                changed_parameters=[] if declared else params, deleted_parameters=[])
    return bytes(TS.serialize_cdr(msg, PE))


def _values(res: SimResult, k: int, ok: bool) -> dict[str, list[float]]:
    u_ad = float(res.u_ad[k]) if ok else 0.0
    return {
        '/plant/state': [res.y_alpha[k], res.y_q[k]],
        '/plant/applied': [res.u_bl[k] + u_ad, res.u_bl[k], u_ad, res.alpha[k], res.q[k],
                           res.s[k], float(ok), res.u_bl[k] + u_ad,  # elevator: no servo
                           float(ok and res.engaged[k])],
        '/reference': [res.r[k]],
        '/baseline/output': [res.u_bl[k], res.y_ref[k], 0.0],
        '/mrac/output': [res.u_ad[k], res.K_z[k, 0], res.K_z[k, 1], res.K_r[k], res.e[k, 0],
                         res.e[k, 1], res.e_norm[k], float(res.in_deadzone[k]),
                         float(res.projecting[k]), 100.0, 100.0, res.dead_zone[k], 1.0,
                         res.e_norm[k], res.K_u[k], *res.estimate[k], float(res.change[k]),
                         float(res.engaged[k])],
    }


def write_run_bag(path: Path, res: SimResult, dt_ns: int, *, run_id: str = 'run-0a1b2c3d',
                  fallback: Iterable[tuple[int, int]] = (),
                  foreign: dict[str, Iterable[int]] | None = None,
                  foreign_id: str = 'run-ffff0000',
                  mrac_fields: tuple[str, ...] | None = None,
                  params: Iterable[tuple[int, bytes]] = ()) -> Path:
    """
    Write ``res`` as a graph bag at ``path``; return the path.

    fallback : sample ranges [k0, k1] (inclusive) where the MRAC is absent.
    foreign : topic -> samples k that also get a message of the graph ``foreign_id`` (same
        stamp, other values), written right after the run's own message.
    mrac_fields : the /mrac/output names to write instead of ``FIELDS`` (an older layout).
    params : (log time ns, ``parameter_event`` bytes) on /parameter_events, each written before
        the first sample stamped after its log time.
    """
    names = dict(FIELDS)
    if mrac_fields is not None:
        names['/mrac/output'] = mrac_fields
    off = set()
    for k0, k1 in fallback:
        off.update(range(k0, k1 + 1))
    extra = {t: set(ks) for t, ks in (foreign or {}).items()}
    qos = [OfferedQos(depth=1000)]
    events = sorted(params, key=lambda item: item[0])
    with BagWriter(path) as w:
        for topic in FIELDS:
            w.add_topic(topic, JS, qos)
        if events:
            w.add_topic('/parameter_events', PE, qos)
        for k in range(len(res.t)):
            t_ns = k * dt_ns
            while events and events[0][0] <= t_ns:
                log_ns, data = events.pop(0)
                w.write('/parameter_events', data, log_ns, log_ns)
            ok = k not in off
            for topic, values in _values(res, k, ok).items():
                if topic == '/mrac/output' and not ok:
                    continue
                values = values[:len(names[topic])]  # an older layout has fewer fields
                w.write(topic, joint_state(t_ns, names[topic], values, run_id), t_ns + 1, t_ns)
                if k in extra.get(topic, ()):
                    w.write(topic, joint_state(t_ns, names[topic], [v + 1.0 for v in values],
                                               foreign_id), t_ns + 2, t_ns)
        for log_ns, data in events:
            w.write('/parameter_events', data, log_ns, log_ns)
    return path
