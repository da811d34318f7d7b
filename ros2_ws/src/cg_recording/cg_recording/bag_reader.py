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
Read a rosbag2 MCAP bag linearly, record by record, as far as it is readable.

``find_mcap(path)`` takes a bag directory (with or without metadata.yaml) or a bare ``.mcap``
file; ``iter_mcap(mcap_path, info)`` yields every message in file order with its channel, CRCs
checked, reading with the ``mcap`` library's stream reader, so a file cut by SIGKILL is read up to
its last complete chunk; ``BagInfo`` collects the bag's facts on the way (closed cleanly or not,
messages per topic, channels, notices). Anything that is not a readable rosbag2 MCAP raises
``BagError`` naming the file and the problem. Replay and reindex read bags with this;
``cg_analysis.bag_run`` turns one into run data.

``GraphSamples`` decides which of a bag's graph samples are the run's own, as the nodes do:
the run id is the header.frame_id of the first /plant/state message that is a graph state with a
run id; a sample with another frame_id (another graph, a ``ros2 topic pub``) is foreign, one of the
run that does not decode as its topic's named vector (other names, another length, 20 MB) is
undecodable. Both are left out and counted, each kind with one line of notice (its text capped in
length), and the rest of the bag is read: ``analyse`` and ``replay`` use it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
import struct
from typing import Iterator, Mapping, Sequence

from cg_common.cdr_vector import MessageError, PositionReader, read_frame_id
import numpy as np
import yaml

__all__ = ['BagError', 'BagInfo', 'ChannelInfo', 'GraphSamples', 'find_mcap', 'iter_mcap']

#: The longest notice text taken from a message (an error naming 10^6 names would be 10 MB).
NOTICE_CHARS = 240


class BagError(ValueError):
    """A bag that cannot be read: names the file and the problem."""


@dataclass(frozen=True)
class ChannelInfo:
    """One MCAP channel: topic, type name, channel metadata and the schema's definition text."""

    topic: str
    type_name: str
    metadata: dict[str, str]
    schema_text: str


@dataclass
class BagInfo:
    """
    What the reader found in a bag.

    closed_cleanly : the MCAP has its footer and summary and metadata.yaml exists.
    notices : human-readable remarks (not closed cleanly, missing samples, ...).
    counts : messages per topic; missing : samples absent per graph topic.
    """

    path: Path
    mcap_path: Path
    closed_cleanly: bool
    profile: str = ''
    counts: dict[str, int] = field(default_factory=dict)
    missing: dict[str, int] = field(default_factory=dict)
    notices: list[str] = field(default_factory=list)
    message_count: int = 0
    channels: dict[str, ChannelInfo] = field(default_factory=dict)


def find_mcap(path: str | Path) -> Path:
    """Return the .mcap file of a bag directory (or ``path`` itself); BagError if none."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag (expected a bag directory or an .mcap file)')
    if path.is_file():
        return path
    meta = path / 'metadata.yaml'
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [path / Path(p).name for p in info['relative_file_paths']]
        except (yaml.YAMLError, KeyError, TypeError) as err:
            raise BagError(f'{meta}: not a rosbag2 metadata file ({err!r})') from err
        if info.get('storage_identifier') != 'mcap':
            raise BagError(f'{meta}: storage {info.get("storage_identifier")!r} is not mcap')
        if len(files) != 1:
            raise BagError(f'{meta}: {len(files)} storage files; this reader takes one')
        if not files[0].is_file():
            raise BagError(f'{meta}: lists {files[0].name}, which does not exist')
        return files[0]
    found = sorted(path.glob('*.mcap'))
    if len(found) != 1:
        raise BagError(f'{path}: expected one .mcap file in the bag directory; found '
                       f'{[p.name for p in found]}')
    return found[0]


def iter_mcap(mcap_path: Path, info: BagInfo) -> Iterator[tuple[ChannelInfo, int, bytes]]:
    """
    Yield (channel, log_time ns, data) of every message in file order, CRCs checked.

    Every channel seen is also put in ``info.channels``. A file cut inside a record (recorder
    killed) ends the iteration with a notice in ``info.notices``; anything else that is not a
    readable rosbag2 MCAP raises ``BagError`` naming the file and the problem.
    """
    from mcap.exceptions import EndOfFile, InvalidMagic, McapError
    from mcap.records import Channel, Footer, Header, Message, Schema
    from mcap.stream_reader import CRCValidationError, StreamReader
    from zstandard import ZstdError

    schemas: dict[int, tuple[str, str]] = {}
    channels: dict[int, ChannelInfo] = {}
    footer = header_seen = False
    with open(mcap_path, 'rb') as handle:
        reader = StreamReader(handle, validate_crcs=True)
        records = reader.records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except CRCValidationError as err:
                raise BagError(f'{mcap_path}: corrupt chunk ({err})') from err
            except (EndOfFile, EOFError, struct.error) as err:
                if info.profile == '' and not header_seen:
                    raise BagError(f'{mcap_path}: not an MCAP file (ends after '
                                   f'{handle.tell()} bytes, before the MCAP header)') from err
                info.notices.append(
                    f'{mcap_path.name}: ends inside a record after {info.message_count} '
                    'messages: the bag was not closed cleanly; read up to the last complete '
                    'chunk')
                break
            except InvalidMagic as err:
                raise BagError(f'{mcap_path}: not an MCAP file ({err})') from err
            except (McapError, ValueError, RuntimeError, ZstdError) as err:
                raise BagError(f'{mcap_path}: corrupt MCAP after {info.message_count} '
                               f'messages ({type(err).__name__}: {err})') from err
            if isinstance(rec, Header):
                header_seen = True
                info.profile = rec.profile
                if rec.profile != 'ros2':
                    raise BagError(f'{mcap_path}: MCAP profile {rec.profile!r}, expected '
                                   "'ros2' (not a rosbag2 bag)")
            elif isinstance(rec, Schema):
                schemas[rec.id] = (rec.name, bytes(rec.data).decode('utf-8', 'replace'))
            elif isinstance(rec, Channel):
                if rec.message_encoding != 'cdr':
                    raise BagError(f'{mcap_path}: channel {rec.topic} has encoding '
                                   f'{rec.message_encoding!r}, expected cdr')
                type_name, text = schemas.get(rec.schema_id, ('', ''))
                channels[rec.id] = ChannelInfo(rec.topic, type_name, dict(rec.metadata), text)
                info.channels.setdefault(rec.topic, channels[rec.id])
            elif isinstance(rec, Message):
                channel = channels.get(rec.channel_id)
                if channel is None:
                    raise BagError(f'{mcap_path}: corrupt MCAP: message #{info.message_count + 1}'
                                   f' refers to channel {rec.channel_id}, which is not defined')
                info.message_count += 1
                info.counts[channel.topic] = info.counts.get(channel.topic, 0) + 1
                yield channel, rec.log_time, rec.data
            elif isinstance(rec, Footer):
                footer = True
    info.closed_cleanly = footer and (
        info.path.is_file() or (info.path / 'metadata.yaml').is_file())
    if not footer and not any('not closed cleanly' in n for n in info.notices):
        info.notices.append(f'{mcap_path.name}: no MCAP footer/summary: the bag was not '
                            'closed cleanly (recorder killed?); read up to the last complete '
                            'chunk')
    elif footer and not info.closed_cleanly:
        info.notices.append(f'{info.path}: metadata.yaml is missing')


def _read_records(mcap_path: Path, info: BagInfo):
    """Yield (topic, type, log_time, data) in file order (``iter_mcap`` without the channel)."""
    for channel, log_time, data in iter_mcap(mcap_path, info):
        yield channel.topic, channel.type_name, log_time, data


def _capped(text: str, limit: int = NOTICE_CHARS) -> str:
    return text if len(text) <= limit else text[:limit] + f'... ({len(text)} characters)'


class GraphSamples:
    """
    Decode a bag's graph samples and tell the run's own from the rest (module docstring).

    Parameters
    ----------
    fields : mapping topic -> field names
        The graph's named vectors (``cg_common.interfaces.FIELDS``).
    alternatives : mapping topic -> sequence of field-name sets, optional
        Other names a topic's samples may hold (older bags: ``cg_analysis.bag_run``).

    Notes
    -----
    ``read(topic, data)`` returns ``(frame_id, t_ns, values)`` or None (undecodable); once the
    bag is read, ``run_frame`` is the run id (b'' for bags without run ids: every sample is the
    run's), ``own(frame)`` says whether a sample is the run's, and ``foreign`` /
    ``undecodable`` count what is left out per topic.

    """

    def __init__(self, fields: Mapping[str, Sequence[str]],
                 alternatives: Mapping[str, Sequence[Sequence[str]]] | None = None) -> None:
        self._fields = fields
        self._alternatives = alternatives or {}
        self.layouts: dict[tuple[str, bytes], PositionReader] = {}
        self._state_frames: list[bytes] = []
        self._decoded: dict[tuple[str, bytes], int] = {}
        self._bad: dict[tuple[str, bytes], int] = {}
        self._first_error: dict[bytes, str] = {}

    def read(self, topic: str, data: bytes) -> tuple[bytes, int, np.ndarray] | None:
        """Return (frame_id, stamp ns, values) of a graph topic's sample, None if undecodable."""
        frame = read_frame_id(data)
        layout = self.layouts.get((topic, frame))
        if layout is None:
            layout = self.layouts[(topic, frame)] = PositionReader(
                self._fields[topic], *self._alternatives.get(topic, ()))
        try:
            t_ns, values = layout.read(data)
        except MessageError as err:
            self._bad[(topic, frame)] = self._bad.get((topic, frame), 0) + 1
            self._first_error.setdefault(frame, _capped(f'{topic}: {err}'))
            return None
        self._decoded[(topic, frame)] = self._decoded.get((topic, frame), 0) + 1
        if topic == '/plant/state' and frame not in self._state_frames:
            self._state_frames.append(frame)
        return frame, t_ns, values

    @property
    def run_frame(self) -> bytes:
        """Return the run id: the first graph state's non-empty frame_id (b'': none has one)."""
        return next((f for f in self._state_frames if f), b'')

    def own(self, frame: bytes) -> bool:
        """Return True for a sample of the run (every sample when the bag has no run ids)."""
        run = self.run_frame
        return not run or frame == run

    @property
    def foreign(self) -> dict[str, int]:
        """Return, per topic, the samples of other frame_ids (decodable or not) left out."""
        out: dict[str, int] = {}
        if self.run_frame:
            for counts in (self._decoded, self._bad):
                for (topic, frame), n in counts.items():
                    if frame != self.run_frame:
                        out[topic] = out.get(topic, 0) + n
        return out

    @property
    def undecodable(self) -> dict[str, int]:
        """Return, per topic, the run's samples that did not decode (left out)."""
        out: dict[str, int] = {}
        for (topic, frame), n in self._bad.items():
            if self.own(frame):
                out[topic] = out.get(topic, 0) + n
        return out

    def notices(self, name: str) -> list[str]:
        """One line per kind of sample left out (``name``: the file, for the text)."""
        out = []
        run_id = self.run_frame.decode('utf-8', 'replace')
        if self.foreign:
            out.append(f'{name}: left out {sum(self.foreign.values())} message(s) of other graphs '
                       f'or senders (frame_id other than the run id {run_id!r}): '
                       + ', '.join(f'{t} {n}' for t, n in self.foreign.items()))
        if self.undecodable:
            first = next(e for f, e in self._first_error.items() if self.own(f))
            out.append(f'{name}: left out {sum(self.undecodable.values())} undecodable '
                       "message(s) of this run (not the topic's named vector): "
                       + ', '.join(f'{t} {n}' for t, n in self.undecodable.items())
                       + f'; the first: {first}')
        return out
