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

"""What a replay sends: a bag's messages of the chosen topics, read and checked at once."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cg_common.cdr_vector import read_stamp
from cg_common.interfaces import FIELDS
from cg_recording.bag_reader import BagError, BagInfo, find_mcap, GraphSamples, iter_mcap
from cg_recording.msg_definition import has_leading_stamp

__all__ = ['load_bag', 'Replay', 'samples_by_stamp']


@dataclass
class Replay:
    """The replayable content of a bag: channels, the chosen topics' messages, reader notices."""

    mcap_path: Path
    types: dict[str, str]
    qos: dict[str, str]
    messages: list[tuple[str, int, bytes]]
    notices: list[str]


def load_bag(bag: Path, topics: list[str] | None = None, *, drop_clock: bool = False,
             stamped: bool = False) -> Replay:
    """
    Read the messages to replay, all of them before anything is published.

    A corrupt or foreign file is a ``BagError`` (nothing was sent); a file cut by SIGKILL is
    replayed up to its last complete chunk, with a notice. ``stamped``: every chosen topic must
    start with a Header or a builtin_interfaces/Time (lock-step groups by that stamp).

    On the graph's per-step topics only the run's own samples are replayed, as the nodes would
    take them (``bag_reader.GraphSamples``): another run's or a neighbour's samples and ones that
    are not their topic's named vector are left out, counted in one notice each.
    """
    mcap_path = find_mcap(bag)
    info = BagInfo(path=Path(bag), mcap_path=mcap_path, closed_cleanly=False)
    wanted = set(topics) if topics else None
    messages = []
    samples = GraphSamples(FIELDS)
    frames: list[bytes | None] = []  # per message: its frame_id on a graph topic, else None
    try:
        for channel, log_time, data in iter_mcap(mcap_path, info):
            if (wanted is None or channel.topic in wanted) and not (
                    drop_clock and channel.topic == '/clock'):
                frame = None
                if channel.topic in FIELDS:
                    got = samples.read(channel.topic, data)
                    if got is None:
                        continue  # undecodable: counted by ``samples``
                    frame = got[0]
                messages.append((channel.topic, log_time, bytes(data)))
                frames.append(frame)
    except OSError as err:
        raise BagError(f'{mcap_path}: cannot read ({err.strerror or err})') from err
    messages = [m for m, frame in zip(messages, frames) if frame is None or samples.own(frame)]
    info.notices.extend(samples.notices(mcap_path.name))
    channels = info.channels
    chosen = set(wanted) if wanted is not None else set(channels)
    if drop_clock:
        chosen.discard('/clock')
    unknown = sorted(chosen - set(channels))
    if unknown:
        raise BagError(f'{mcap_path}: no topic(s) {unknown} in the bag; it has '
                       f'{sorted(channels)}')
    if not chosen:
        raise BagError(f'{mcap_path}: no topics to replay')
    if stamped:
        unstamped = sorted(t for t in chosen if not has_leading_stamp(channels[t].schema_text))
        if unstamped:
            raise BagError(f'{mcap_path}: --lockstep groups messages by header.stamp; '
                           f'{unstamped} have no leading Header / Time')
    return Replay(mcap_path, {t: channels[t].type_name for t in sorted(chosen)},
                  {t: channels[t].metadata.get('offered_qos_profiles', '') for t in chosen},
                  messages, list(info.notices))


def samples_by_stamp(messages: list[tuple[str, int, bytes]]
                     ) -> list[tuple[int, list[tuple[str, bytes]]]]:
    """Group messages by their leading stamp (ns), in stamp order; file order within a stamp."""
    by_stamp: dict[int, list[tuple[str, bytes]]] = {}
    for topic, _, data in messages:
        by_stamp.setdefault(read_stamp(data) or 0, []).append((topic, data))
    return sorted(by_stamp.items())
