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
A recorded graph bag as run data: the simulator's ``SimResult`` plus the bag's facts.

``read_bag(path)`` takes a bag directory or a bare ``.mcap`` (a file cut by SIGKILL is read up to
its last complete chunk) and returns a ``BagRun``: the ``SimResult`` of the graph's topics (one
row per plant step, aligned on the stamps t_k), the ``BagInfo``, the nodes' parameters from
/parameter_events (``params``, ``parameter_history``) and the /plant/applied ``mrac_ok`` flags.
Only the samples of the bag's own run are kept (``GraphSamples``); the others are counted.
A bag that cannot be read raises ``BagError`` naming the file. What is kept, left out and read
from older bags: docs/recording-and-analysis.md, "Reading a bag".
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from cg_common.interfaces import BEFORE, EARLIER_FIELDS, FIELDS
from cg_recording.bag_reader import BagError, BagInfo, find_mcap, GraphSamples, iter_mcap
from cg_sim.simulator import SimResult
import numpy as np

__all__ = ['BagError', 'BagRun', 'ParameterRecord', 'read_bag']


class ParameterRecord(NamedTuple):
    """
    One parameter value in a bag's /parameter_events.

    t_ns : log time (ns; simulation time in lock-step); node : name without the leading '/';
    declared : True for a declaration (``new_parameters``: the node's own, or the recorder's
    snapshot of the node), False for a live change (``changed_parameters``).
    """

    t_ns: int
    node: str
    name: str
    value: Any
    declared: bool


@dataclass
class BagRun:
    """
    A bag as run data: ``result`` (SimResult), ``info`` and the declared ``params``.

    run_id : the ``header.frame_id`` of the bag's first /plant/state message (its graph's run
        id; '' in bags recorded before run ids existed, and then every sample is kept).
    foreign_samples : per topic, the messages left out because their frame_id is another run's.
    undecodable_samples : per topic, the run's messages left out because they do not decode.
    mrac_ok : the /plant/applied ``mrac_ok`` flag per row of ``result`` (True: u_ad applied).
    mrac_in_run : the run had an MRAC (plant parameter ``mrac_enabled``, else any /mrac/output
        sample or mrac_ok = 1); False for a baseline-only run, where mrac_ok is 0 throughout.
    parameter_history : every parameter value on /parameter_events, by log time.
    """

    result: SimResult
    info: BagInfo
    params: dict[str, dict[str, Any]]
    name: str = ''
    run_id: str = ''
    foreign_samples: dict[str, int] = field(default_factory=dict)
    undecodable_samples: dict[str, int] = field(default_factory=dict)
    mrac_ok: np.ndarray | None = None
    mrac_in_run: bool = False
    parameter_history: list[ParameterRecord] = field(default_factory=list)


def _parameter_value(value: Any) -> Any:
    kinds = {1: 'bool_value', 2: 'integer_value', 3: 'double_value', 4: 'string_value',
             5: 'byte_array_value', 6: 'bool_array_value', 7: 'integer_array_value',
             8: 'double_array_value', 9: 'string_array_value'}
    attr = kinds.get(int(value.type))
    out = getattr(value, attr) if attr else None
    return out.tolist() if isinstance(out, np.ndarray) else out


def read_bag(path: str | Path) -> BagRun:
    """
    Read the graph's topics of a bag into a ``BagRun`` (see module docstring).

    Raises
    ------
    BagError
        Not a bag / not MCAP / not rosbag2 / corrupt, or no /plant/applied samples at all.

    """
    from rosbags.serde import SerdeError
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    mcap_path = find_mcap(path)
    info = BagInfo(path=path, mcap_path=mcap_path, closed_cleanly=False)
    # topic -> frame_id -> stamp -> values: the run id is known only once /plant/state is seen
    by_frame: dict[str, dict[bytes, dict[int, np.ndarray]]] = {t: {} for t in FIELDS}
    history: list[ParameterRecord] = []
    undecodable = 0
    samples = GraphSamples(FIELDS, {t: EARLIER_FIELDS.get(t, ()) for t in FIELDS})
    typestore = None
    try:
        for channel, log_ns, data in iter_mcap(mcap_path, info):
            topic = channel.topic
            if topic in by_frame:
                got = samples.read(topic, data)
                if got is not None:
                    frame, t_ns, pos = got
                    by_frame[topic].setdefault(frame, {})[t_ns] = pos
            elif topic == '/parameter_events':
                typestore = typestore or get_typestore(Stores.ROS2_JAZZY)
                try:
                    ev = typestore.deserialize_cdr(data, channel.type_name)
                except SerdeError as err:
                    undecodable += 1
                    if undecodable == 1:
                        info.notices.append(f'{mcap_path.name}: undecodable /parameter_events '
                                            f'message(s) left out ({str(err)[:200]})')
                    continue
                node = ev.node.lstrip('/')
                for declared, group in ((True, ev.new_parameters), (False, ev.changed_parameters)):
                    history += [ParameterRecord(int(log_ns), node, p.name,
                                                _parameter_value(p.value), declared)
                                for p in group]
    except OSError as err:
        raise BagError(f'{mcap_path}: cannot read ({err})') from err
    history.sort(key=lambda rec: rec.t_ns)  # stable: file order within one log time
    params: dict[str, dict[str, Any]] = {}
    for rec in history:
        params.setdefault(rec.node, {})[rec.name] = rec.value
    run_frame = samples.run_frame
    vectors = _own_samples(by_frame, run_frame)
    foreign = samples.foreign
    run_id = run_frame.decode('utf-8', 'replace')
    info.notices.extend(samples.notices(mcap_path.name))
    result, mrac_ok = _assemble(vectors, info, mcap_path)
    enabled = params.get('plant', {}).get('mrac_enabled')
    in_run = bool(enabled) if enabled is not None else bool(
        vectors['/mrac/output'] or np.any(mrac_ok))
    return BagRun(result=result, info=info, params=params, name=path.name, run_id=run_id,
                  foreign_samples=foreign, undecodable_samples=samples.undecodable,
                  mrac_ok=mrac_ok, mrac_in_run=in_run, parameter_history=history)


def _own_samples(by_frame: dict[str, dict[bytes, dict[int, np.ndarray]]],
                 run_frame: bytes) -> dict[str, dict[int, np.ndarray]]:
    """Per topic the samples stamped with the run id ``run_frame`` (every sample if empty)."""
    vectors: dict[str, dict[int, np.ndarray]] = {}
    for topic, frames in by_frame.items():
        if run_frame:
            vectors[topic] = frames.get(run_frame, {})
        else:
            vectors[topic] = {}
            for samples in frames.values():
                vectors[topic].update(samples)
    return vectors


def _seconds(stamps: np.ndarray) -> np.ndarray:
    """Stamps (ns) -> s as the simulator computes them (k * dt_s) when they are k * dt_ns."""
    steps = np.diff(stamps)
    dt_ns = int(steps[steps > 0].min()) if (steps > 0).any() else 0
    if dt_ns and not np.any(stamps % dt_ns):
        return (stamps // dt_ns).astype(float) * (dt_ns / 1e9)
    return stamps * 1e-9


def _assemble(vectors: dict[str, dict[int, np.ndarray]], info: BagInfo,
              mcap_path: Path) -> tuple[SimResult, np.ndarray]:
    """Build the SimResult (one row per /plant/applied stamp) and its mrac_ok flags."""
    applied = vectors['/plant/applied']
    if not applied:
        raise BagError(f'{mcap_path}: no /plant/applied samples '
                       f'(topics found: {sorted(info.counts) or "none"})')
    stamps = np.array(sorted(applied), dtype=np.int64)

    def table(topic: str) -> np.ndarray:
        width = len(FIELDS[topic])
        before = np.array(BEFORE[topic])
        out = np.full((len(stamps), width), np.nan)
        got = vectors[topic]
        for i, t in enumerate(stamps):
            v = got.get(int(t))
            if v is not None:  # a bag of EARLIER_FIELDS: the fields added since as before
                out[i, :len(v)] = v
                out[i, len(v):] = before[len(v):]
        missing = int(np.isnan(out[:, 0]).sum())
        if got and missing:
            info.missing[topic] = missing
            info.notices.append(f'{topic}: {missing} of {len(stamps)} samples missing')
        return out

    def col(topic: str, name: str, tab: dict[str, np.ndarray]) -> np.ndarray:
        return tab[topic][:, FIELDS[topic].index(name)]

    tabs = {t: table(t) for t in FIELDS}
    have_mrac = bool(vectors['/mrac/output'])
    n = len(stamps)
    zeros = np.zeros(n)
    mrac = (lambda name: col('/mrac/output', name, tabs)) if have_mrac else (lambda name: zeros)
    mrac_ok = col('/plant/applied', 'mrac_ok', tabs) > 0.5
    return SimResult(
        t=_seconds(stamps),
        alpha=col('/plant/applied', 'alpha_true', tabs),
        q=col('/plant/applied', 'q_true', tabs),
        y_alpha=col('/plant/state', 'alpha', tabs),
        y_q=col('/plant/state', 'q', tabs),
        r=col('/reference', 'r', tabs),
        y_ref=col('/baseline/output', 'y_ref', tabs),
        u_bl=col('/plant/applied', 'u_bl', tabs),
        u_ad=col('/plant/applied', 'u_ad', tabs),
        u=col('/plant/applied', 'u', tabs),
        K_z=np.column_stack([mrac('K_alpha'), mrac('K_alphadot')]),
        K_r=mrac('K_r').copy(),
        e=np.column_stack([mrac('e_alpha'), mrac('e_alphadot')]),
        e_norm=mrac('e_norm').copy(),
        in_deadzone=mrac('in_deadzone') > 0.5,
        projecting=mrac('projecting') > 0.5,
        s=col('/plant/applied', 'cg_s', tabs),
        dead_zone=mrac('dead_zone').copy(),
        K_u=mrac('K_u').copy(),
        estimate=np.column_stack([mrac('a21_hat'), mrac('a22_hat'), mrac('b2_hat')]),
        change=mrac('change') > 0.5,
        engaged=mrac('engaged').copy(),
    ), mrac_ok
