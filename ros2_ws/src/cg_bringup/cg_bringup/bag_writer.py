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
A rosbag2 (Jazzy, metadata version 9) compatible MCAP bag writer on the ``mcap`` library.

Layout written, as rosbag2_storage_mcap does: profile ``ros2``; one schema per type (encoding
``ros2msg``, data = the full definition text of ``msg_definition.message_definition``); one channel
per topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` = YAML list of the offered
QoS, ``topic_type_hash`` = REP-2011 hash); messages with log_time = receive time and
publish_time = send time (ns), sequence 0. On ``close()`` a Metadata record ``rosbag2`` with key
``serialized_metadata`` (the bag metadata YAML), the summary (schemas, channels, statistics, chunk
and metadata indexes) and the bag directory's ``metadata.yaml``.

Crash safety: the file is written unbuffered, so each finished chunk is on disk as soon as it is
finished. A chunk is finished when it holds ``chunk_size`` bytes or when ``flush()`` is called
(the recorder calls it every ``flush_period_s``). After SIGKILL everything up to the last finished
chunk is readable; the summary and metadata.yaml are missing, which ``bag_reader`` reports as
"not closed cleanly". Memory: one chunk plus one index entry per finished chunk.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import io
import os
from pathlib import Path
from typing import Any

from cg_bringup.msg_definition import has_leading_stamp, message_definition, type_hash
from mcap.writer import CompressionType, Writer
import yaml

__all__ = ['BagWriter', 'BagWriterError', 'COMPRESSIONS', 'INFINITE_NS', 'OfferedQos',
           'bag_metadata', 'qos_profiles_yaml']

#: RMW_DURATION_INFINITE in ns (9223372036 s + 854775807 ns).
INFINITE_NS = 2 ** 63 - 1
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
_LIBRARY = 'cg_bringup.bag_writer (mcap-python, rosbag2 jazzy layout)'


class BagWriterError(RuntimeError):
    """The bag cannot be written (path exists, unknown topic, closed writer)."""


@dataclass(frozen=True)
class OfferedQos:
    """One publisher's offered QoS, in rosbag2's version-9 vocabulary (durations in ns)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def as_yaml_dict(self) -> dict[str, Any]:
        """Return the mapping rosbag2_storage's ``convert<Rosbag2QoS>::encode`` writes."""
        def dur(ns: int) -> dict[str, int]:
            return {'sec': int(ns) // 1_000_000_000, 'nsec': int(ns) % 1_000_000_000}
        return {'history': self.history, 'depth': int(self.depth),
                'reliability': self.reliability, 'durability': self.durability,
                'deadline': dur(self.deadline_ns), 'lifespan': dur(self.lifespan_ns),
                'liveliness': self.liveliness,
                'liveliness_lease_duration': dur(self.liveliness_lease_duration_ns),
                'avoid_ros_namespace_conventions': bool(self.avoid_ros_namespace_conventions)}


def _dump(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def qos_profiles_yaml(profiles: list[OfferedQos]) -> str:
    """Return the channel metadata ``offered_qos_profiles``: a YAML list ('' for none)."""
    return _dump([p.as_yaml_dict() for p in profiles]) if profiles else ''


@dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos: list[OfferedQos]
    type_hash: str
    stamped: bool
    count: int = 0


@dataclass
class _Times:
    start_ns: int | None = None
    end_ns: int = 0
    count: int = 0

    def add(self, t_ns: int) -> None:
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = max(self.end_ns, t_ns)
        self.count += 1


def bag_metadata(*, file_name: str, topics: list[dict[str, Any]], start_ns: int,
                 duration_ns: int, message_count: int, custom_data: dict[str, str],
                 ros_distro: str) -> dict[str, Any]:
    """
    Return the ``rosbag2_bagfile_information`` mapping (version 9) of a one-file MCAP bag.

    ``topics`` holds dicts with keys name, type, qos (list of OfferedQos), type_hash, count.
    """
    return {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration_ns)},
        'starting_time': {'nanoseconds_since_epoch': int(start_ns)},
        'message_count': int(message_count),
        'topics_with_message_count': [
            {'topic_metadata': {'name': t['name'], 'type': t['type'],
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': [q.as_yaml_dict() for q in t['qos']],
                                'type_description_hash': t['type_hash']},
             'message_count': int(t['count'])}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': int(start_ns)},
                   'duration': {'nanoseconds': int(duration_ns)},
                   'message_count': int(message_count)}],
        'custom_data': dict(custom_data),
        'ros_distro': ros_distro,
    }


class _UnbufferedSink:
    """Write-through file: every ``write`` reaches the OS at once (survives SIGKILL)."""

    def __init__(self, path: Path) -> None:
        self._raw = io.FileIO(path, 'xb')
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = self._raw.write(view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()


@dataclass
class BagWriter:
    """
    Write one rosbag2 MCAP bag directory ``<bag_dir>/<bag name>_0.mcap`` + metadata.yaml.

    Parameters
    ----------
    bag_dir : str or Path
        Directory to create; it must not exist yet (as ``ros2 bag record -o``).
    chunk_size : int
        Bytes of (uncompressed) messages per chunk; rosbag2's default is 768 KiB.
    compression : {'zstd', 'none', 'lz4'}
        Chunk compression (rosbag2's own presets use none or zstd).
    custom_data : dict, optional
        Written to metadata.yaml ``custom_data``.
    ros_distro : str

    """

    bag_dir: str | Path
    chunk_size: int = 768 * 1024
    compression: str = 'zstd'
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = field(default_factory=lambda: os.environ.get('ROS_DISTRO', 'jazzy'))

    def __post_init__(self) -> None:
        self.bag_dir = Path(self.bag_dir)
        if self.compression not in COMPRESSIONS:
            raise BagWriterError(f'unknown compression {self.compression!r}; expected one of '
                                 f'{sorted(COMPRESSIONS)}')
        if int(self.chunk_size) < 1024:
            raise BagWriterError(f'chunk_size must be >= 1024 bytes; found {self.chunk_size}')
        if self.bag_dir.exists():
            raise BagWriterError(f'bag directory {self.bag_dir} exists already; not overwriting')
        self.bag_dir.mkdir(parents=True)
        self.file_name = f'{self.bag_dir.name}_0.mcap'
        self.path = self.bag_dir / self.file_name
        self._sink = _UnbufferedSink(self.path)
        self._writer = Writer(self._sink, chunk_size=int(self.chunk_size),
                              compression=COMPRESSIONS[self.compression])
        self._writer.start(profile='ros2', library=_LIBRARY)
        self._schemas: dict[str, int] = {}
        self._stamped: dict[str, bool] = {}
        self._topics: dict[str, _Topic] = {}
        self._times = _Times()
        self.closed = False
        self._custom = {'recorder': 'cg_bringup', **self.custom_data}

    # -- topics -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: list[OfferedQos] | None = None,
                  topic_type_hash: str | None = None) -> None:
        """Register ``name`` (a channel) of ``type_name``; its schema is written once per type."""
        self._check_open()
        if name in self._topics:
            raise BagWriterError(f'topic {name!r} was added already')
        if type_name not in self._schemas:
            encoding, text = message_definition(type_name)
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=text.encode('utf-8'))
            self._stamped[type_name] = encoding == 'ros2msg' and has_leading_stamp(text)
        qos = list(qos or [])
        hash_ = topic_type_hash if topic_type_hash else type_hash(type_name)
        channel_id = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': qos_profiles_yaml(qos), 'topic_type_hash': hash_})
        self._topics[name] = _Topic(name, type_name, channel_id, qos, hash_,
                                    self._stamped[type_name])

    def has_topic(self, name: str) -> bool:
        """Return True once ``add_topic(name, ...)`` was called."""
        return name in self._topics

    def is_stamped(self, name: str) -> bool:
        """Return True if ``name``'s type starts with a Header / Time (publish time = stamp)."""
        return self._topics[name].stamped

    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return {t.name: t.count for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._times.count

    # -- messages -----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """Append one serialized (CDR) message of ``topic``."""
        t = self._topics.get(topic)
        if t is None:
            raise BagWriterError(f'topic {topic!r} was not added; known: {sorted(self._topics)}')
        self._writer.add_message(t.channel_id, log_time=int(log_time_ns), data=data,
                                 publish_time=int(publish_time_ns), sequence=0)
        t.count += 1
        self._times.add(int(log_time_ns))

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (no fsync)."""
        self._check_open()
        self._writer.flush()

    # -- closing ------------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """Return the ``rosbag2_bagfile_information`` mapping for what was written so far."""
        start = self._times.start_ns or 0
        duration = self._times.end_ns - start if self._times.count else 0
        topics = [{'name': t.name, 'type': t.type_name, 'qos': t.qos, 'type_hash': t.type_hash,
                   'count': t.count} for t in self._topics.values()]
        return bag_metadata(file_name=self.file_name, topics=topics, start_ns=start,
                            duration_ns=duration, message_count=self._times.count,
                            custom_data=self._custom, ros_distro=self.ros_distro)

    def close(self) -> Path:
        """Write the ``rosbag2`` metadata record, the summary and metadata.yaml; return bag_dir."""
        if self.closed:
            return self.bag_dir
        info = self.metadata()
        self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(info)})
        self._writer.finish()
        self._sink.fsync()
        self._sink.close()
        tmp = self.bag_dir / 'metadata.yaml.tmp'
        tmp.write_text(_dump({'rosbag2_bagfile_information': info}))
        tmp.replace(self.bag_dir / 'metadata.yaml')
        self.closed = True
        return self.bag_dir

    def _check_open(self) -> None:
        if self.closed:
            raise BagWriterError(f'bag {self.bag_dir} is closed')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
