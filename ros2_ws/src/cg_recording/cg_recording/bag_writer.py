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
publish_time = send time (ns), sequence 0. Right after the header a Metadata record
``cg_bringup.recording`` (keys ``custom_data``: YAML mapping, ``ros_distro``), so that ``reindex``
can rebuild metadata.yaml of a bag that was never closed. On ``close()`` a Metadata record
``rosbag2`` with key ``serialized_metadata`` (the bag metadata YAML), the summary (schemas,
channels, statistics, chunk and metadata indexes) and the bag directory's ``metadata.yaml``.

Crash safety: the file is written unbuffered, so each finished chunk is on disk as soon as it is
finished. A chunk is finished when it holds ``chunk_size`` bytes or when ``flush()`` is called
(the recorder calls it every ``flush_period_s``). After SIGKILL everything up to the last finished
chunk is readable; the summary and metadata.yaml are missing, which ``bag_reader`` reports as
"not closed cleanly" and ``reindex`` repairs. Memory: one chunk plus one index entry per finished
chunk.

Disk full: the bag directory holds a reserve file (``RESERVE_NAME``, allocated, kept at
``reserve_bytes()`` of what the summary and metadata will need, growing with the chunks
written). ``close()`` deletes it first. When a write fails with ENOSPC (or EDQUOT / EFBIG), the
writer raises ``BagDiskFullError`` and stops; ``close()`` then deletes the reserve, cuts the file
after its last complete chunk and finishes it in place (``reindex.finish_in_place``): a complete
bag of every message in complete chunks, plus metadata.yaml.

Over 400 lines: one file format, rosbag2's MCAP layout, written.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import errno
import io
import os
from pathlib import Path
from typing import Any

from cg_recording.bag_format import (bag_metadata, dump_metadata, dump_yaml, INFINITE_NS,
                                     METADATA_RECORD, OfferedQos, RECORDING_RECORD, RESERVE_NAME,
                                     write_metadata_yaml)
from cg_recording.msg_definition import has_leading_stamp, message_definition, type_hash
from cg_recording.reindex import finish_in_place, ReindexError
from mcap.records import Channel, Message, Schema
from mcap.writer import CompressionType, Writer

__all__ = ['BagDiskFullError', 'BagWriter', 'BagWriterError', 'COMPRESSIONS', 'INFINITE_NS',
           'METADATA_RECORD', 'OfferedQos', 'RECORDING_RECORD', 'RESERVE_NAME', 'bag_metadata',
           'dump_metadata', 'is_disk_full', 'qos_profiles_yaml', 'write_metadata_yaml']

COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
_LIBRARY = 'cg_recording.bag_writer (mcap-python, rosbag2 jazzy layout)'
#: Reserve = RESERVE_MARGIN + 2 x (what the summary and metadata need now), rounded up to
#: RESERVE_STEP (measured need: docs/recording-and-analysis.md, "Disk full").
RESERVE_MARGIN = 16 * 1024
RESERVE_STEP = 16 * 1024
#: errno values that mean "the disk (or quota, or file size limit) is full".
_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


class BagWriterError(RuntimeError):
    """The bag cannot be written (path exists, unknown topic, closed writer)."""


class BagDiskFullError(BagWriterError):
    """No space left for the bag: the writer stopped; ``close()`` finishes what fits."""


def is_disk_full(err: BaseException) -> bool:
    """Return True if ``err`` is an OSError meaning the disk, quota or file size is full."""
    return isinstance(err, OSError) and err.errno in _FULL_ERRNOS


def qos_profiles_yaml(profiles: list[OfferedQos]) -> str:
    """Return the channel metadata ``offered_qos_profiles``: a YAML list ('' for none)."""
    return dump_yaml([p.as_yaml_dict() for p in profiles]) if profiles else ''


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


def _allocate(fd: int, start: int, end: int) -> None:
    """Give the file ``fd`` real blocks for bytes [start, end) (not a sparse hole)."""
    if hasattr(os, 'posix_fallocate'):
        os.posix_fallocate(fd, start, end - start)
        return
    os.lseek(fd, start, os.SEEK_SET)
    block = bytes(64 * 1024)
    left = end - start
    while left > 0:
        left -= os.write(fd, block[:min(left, len(block))])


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

    Raises
    ------
    BagWriterError
        Bad arguments, the directory exists, or (``BagDiskFullError``) no space to start.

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
        self.file_name = f'{self.bag_dir.name}_0.mcap'
        self.path = self.bag_dir / self.file_name
        self.reserve_path = self.bag_dir / RESERVE_NAME
        self._schemas: dict[str, int] = {}
        self._schema_bytes = 0
        self._channel_bytes = 0
        self._stamped: dict[str, bool] = {}
        self._topics: dict[str, _Topic] = {}
        self._times = _Times()
        self._chunks = 0
        self._reserved = 0
        # Schema / Channel records and messages (channel id, log ns, publish ns, data) not yet
        # in a finished chunk (one chunk at most): written by close() after a failure, as far as
        # they fit.
        self._pending: list[Schema | Channel | tuple[int, int, int, bytes]] = []
        self._custom = {'recorder': 'cg_bringup', **self.custom_data}
        #: Set once a write failed (BagDiskFullError or BagWriterError); writing stopped.
        self.failed: BagWriterError | None = None
        #: After a failure: the ``reindex.ReindexResult`` of finishing the file in place.
        self.salvage = None
        self.closed = False
        try:
            self.bag_dir.mkdir(parents=True)
        except OSError as err:
            raise self._start_error(err) from None
        try:
            self._sink = _UnbufferedSink(self.path)
            self._writer = Writer(self._sink, chunk_size=int(self.chunk_size),
                                  compression=COMPRESSIONS[self.compression])
            self._writer.start(profile='ros2', library=_LIBRARY)
            self._writer.add_metadata(RECORDING_RECORD, {'custom_data': dump_yaml(self._custom),
                                                         'ros_distro': self.ros_distro})
            self._grow_reserve()
        except OSError as err:
            self._abandon()
            raise self._start_error(err) from None

    def _start_error(self, err: OSError) -> BagWriterError:
        if is_disk_full(err):
            return BagDiskFullError(f'no space left on {self.bag_dir.parent} to start the bag '
                                    f'{self.bag_dir.name}')
        return BagWriterError(f'cannot create the bag {self.bag_dir}: {err.strerror or err}')

    def _abandon(self) -> None:
        """Remove what a failed start created (the directory is new, nothing is recorded)."""
        sink = getattr(self, '_sink', None)
        if sink is not None:
            sink.close()
        for p in (self.path, self.reserve_path):
            p.unlink(missing_ok=True)
        self.bag_dir.rmdir()

    # -- topics -------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: list[OfferedQos] | None = None,
                  topic_type_hash: str | None = None) -> None:
        """Register ``name`` (a channel) of ``type_name``; its schema is written once per type."""
        self._check_writable()
        if name in self._topics:
            raise BagWriterError(f'topic {name!r} was added already')
        qos = list(qos or [])
        hash_ = topic_type_hash if topic_type_hash else type_hash(type_name)
        metadata = {'offered_qos_profiles': qos_profiles_yaml(qos), 'topic_type_hash': hash_}
        if type_name not in self._schemas:
            encoding, text = message_definition(type_name)
            data = text.encode('utf-8')
            # the ids mcap's Writer gives: 1, 2, ... in registration order
            schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding,
                            name=type_name)
            self._schemas[type_name] = self._call(
                self._writer.register_schema, schema, name=type_name, encoding=encoding,
                data=data)
            self._schema_bytes += len(data) + len(type_name) + len(encoding) + 21
            self._stamped[type_name] = encoding == 'ros2msg' and has_leading_stamp(text)
        channel = Channel(id=len(self._topics) + 1, topic=name, message_encoding='cdr',
                          metadata=metadata, schema_id=self._schemas[type_name])
        channel_id = self._call(self._writer.register_channel, channel, topic=name,
                                message_encoding='cdr', schema_id=self._schemas[type_name],
                                metadata=metadata)
        self._channel_bytes += 25 + len(name) + sum(8 + len(k) + len(v.encode('utf-8'))
                                                    for k, v in metadata.items())
        self._topics[name] = _Topic(name, type_name, channel_id, qos, hash_,
                                    self._stamped[type_name])
        self._grow_reserve_or_fail()

    def has_topic(self, name: str) -> bool:
        """Return True once ``add_topic(name, ...)`` was called."""
        return name in self._topics

    def is_stamped(self, name: str) -> bool:
        """Return True if ``name``'s type starts with a Header / Time (publish time = stamp)."""
        return self._topics[name].stamped

    def counts(self) -> dict[str, int]:
        """Messages per topic so far (after a failure: those the finished bag holds)."""
        if self.salvage is not None:
            return dict(self.salvage.counts)
        return {t.name: t.count for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        """Messages written so far (after a failure: those the finished bag holds)."""
        if self.salvage is not None:
            return self.salvage.messages
        return self._times.count

    # -- messages -----------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        """
        Append one serialized (CDR) message of ``topic``.

        Raises
        ------
        BagDiskFullError
            No space left (also raised by every later call); ``close()`` finishes the bag.

        """
        t = self._topics.get(topic)
        if t is None:
            raise BagWriterError(f'topic {topic!r} was not added; known: {sorted(self._topics)}')
        if self.failed is not None or self.closed:
            self._check_writable()
        log_ns, pub_ns = int(log_time_ns), int(publish_time_ns)
        # the hot path of _call, inlined; a message is pending as a tuple until on disk
        self._pending.append((t.channel_id, log_ns, pub_ns, data))
        t.count += 1
        self._times.add(log_ns)
        sink = self._sink
        before = sink._pos
        try:
            self._writer.add_message(t.channel_id, log_time=log_ns, data=data,
                                     publish_time=pub_ns, sequence=0)
        except OSError as err:
            self._fail(err)
        if sink._pos != before:  # a chunk was finished
            self._pending.clear()
            self._chunk_done()

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (no fsync)."""
        self._check_writable()
        self._call(self._writer.flush, None)

    def _call(self, method: Any, record: Schema | Channel | None, *args: Any,
              **kwargs: Any) -> Any:
        """
        Call a ``Writer`` method that adds ``record`` (kept pending until a chunk is on disk).

        A write error stops the writer (``_fail``). Only finishing a chunk writes to the file
        while recording, so a moved file position means every pending record is on disk.
        """
        if record is not None:
            self._pending.append(record)
        before = self._sink.tell()
        try:
            out = method(*args, **kwargs)
        except OSError as err:
            self._fail(err)
        if self._sink.tell() != before:
            self._pending.clear()
            self._chunk_done()
        return out

    # -- disk space ---------------------------------------------------------------------------
    def summary_bytes(self) -> int:
        """
        Upper estimate of the bytes ``close()`` writes now (B).

        The rosbag2 Metadata record, the summary (schemas, channels, statistics, one chunk index
        per chunk, metadata indexes, summary offsets, footer) and metadata.yaml.
        """
        info = self.metadata()
        record = len(dump_yaml(info))
        yaml_file = len(dump_yaml({'rosbag2_bagfile_information': info}))
        n_channels = len(self._topics)
        chunk_indexes = (self._chunks + 1) * (100 + 10 * n_channels)
        fixed = 1024 + 10 * n_channels  # data end, statistics, indexes, offsets, footer, magic
        return (record + 64 + yaml_file + self._schema_bytes + self._channel_bytes
                + chunk_indexes + fixed)

    def reserve_bytes(self) -> int:
        """Size the reserve file is kept at now (B): 2 x ``summary_bytes()`` + a margin."""
        want = RESERVE_MARGIN + 2 * self.summary_bytes()
        return -(-want // RESERVE_STEP) * RESERVE_STEP

    def _grow_reserve(self) -> None:
        """Allocate the reserve file up to ``reserve_bytes()``; OSError if the disk is full."""
        want = self.reserve_bytes()
        if self._reserved < 0 or want <= self._reserved:
            return
        try:
            fd = os.open(self.reserve_path, os.O_WRONLY | os.O_CREAT, 0o644)
            try:
                _allocate(fd, self._reserved, want)
            finally:
                os.close(fd)
        except OSError as err:
            if is_disk_full(err):
                raise
            self._reserved = -1  # the file system cannot allocate: record without a reserve
            self.reserve_path.unlink(missing_ok=True)
            return
        self._reserved = want

    def _grow_reserve_or_fail(self) -> None:
        try:
            self._grow_reserve()
        except OSError as err:
            self._fail(err)

    def _chunk_done(self) -> None:
        self._chunks += 1
        self._grow_reserve_or_fail()

    def _fail(self, err: OSError) -> None:
        """Stop writing after ``err``; raise the BagWriterError that says why."""
        if is_disk_full(err):
            self.failed = BagDiskFullError(f'no space left on {self.bag_dir}')
        else:
            self.failed = BagWriterError(f'cannot write {self.path}: {err.strerror or err}')
        raise self.failed from None

    def _check_writable(self) -> None:
        if self.closed:
            raise BagWriterError(f'bag {self.bag_dir} is closed')
        if self.failed is not None:
            raise self.failed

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
        """
        Write the ``rosbag2`` metadata record, the summary and metadata.yaml; return bag_dir.

        After a failed write (``failed`` set): cut the file after its last complete chunk and
        finish it in place (``salvage`` holds what the bag then contains).

        Raises
        ------
        BagWriterError
            The bag could not be finished even so (it is left as after SIGKILL: ``reindex``).

        """
        if self.closed:
            return self.bag_dir
        if self.failed is None:
            try:
                self.reserve_path.unlink(missing_ok=True)
                self._writer.flush()  # the last chunk first: the rosbag2 record ends the data
                info = self.metadata()
                self._writer.add_metadata(METADATA_RECORD,
                                          {'serialized_metadata': dump_yaml(info)})
                self._writer.finish()
                self._sink.fsync()
                self._sink.close()
                write_metadata_yaml(self.bag_dir, info)
                self.closed = True
                return self.bag_dir
            except OSError as err:
                try:
                    self._fail(err)
                except BagWriterError:
                    pass
        return self._finish_failed()

    def _finish_failed(self) -> Path:
        try:
            self._sink.close()
        except OSError:
            pass
        self.reserve_path.unlink(missing_ok=True)
        try:
            pending = [Message(channel_id=r[0], log_time=r[1], data=r[3], publish_time=r[2],
                               sequence=0) if isinstance(r, tuple) else r for r in self._pending]
            self.salvage = finish_in_place(self.path, custom_data=self._custom,
                                           ros_distro=self.ros_distro, pending=pending,
                                           compression=self.compression)
        except (OSError, ReindexError) as err:
            raise BagWriterError(f'{self.failed}; the bag could not be finished either '
                                 f'({err}); run reindex on it once there is space') from None
        self.closed = True
        return self.bag_dir

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
