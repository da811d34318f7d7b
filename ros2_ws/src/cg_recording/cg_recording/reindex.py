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
Make a bag that was never closed complete again, as ``ros2 bag reindex`` does: ``reindex BAG_DIR``.

A recorder killed by SIGKILL (or a power cut) leaves an MCAP file without summary and footer and no
metadata.yaml: rosbags, mcap's indexed reader and mcap_ros2 refuse it. ``reindex_bag`` reads the
file record by record, keeps every complete chunk (CRC checked) with its messages, schemas and
channels exactly as written, drops what follows the last complete chunk (a chunk cut short, a
partial index; nothing is invented), and writes a new file: the kept bytes verbatim, the message
indexes of a last chunk whose own were cut off, the ``rosbag2`` Metadata record, the summary
(schemas, channels, statistics, chunk / metadata / attachment indexes, summary offsets) and the
footer, as ``bag_writer.BagWriter.close`` writes them. metadata.yaml comes from the same function
the recorder uses (``bag_format.bag_metadata``; custom data and distro from the recording's start
record), so a reindexed bag's metadata.yaml is what the recorder would have written for the
messages it holds.

The new file is written next to the old one (``<name>.mcap.tmp``) and renamed over it; the
original stays as ``<name>.mcap.orig`` (a hard link where the file system allows, else renamed).
A leftover recorder reserve file (``bag_format.RESERVE_NAME``) is deleted. Do not run it on a bag
that is still being recorded.

Exit codes of ``reindex``: 0 the bag was repaired, or only metadata.yaml was missing and was
written, or the bag is complete already (nothing is rewritten); 2 unusable input (no such
directory, no or several .mcap files, an empty or non-MCAP file, not a rosbag2 profile, an earlier
``.orig`` in the way, cannot write), one line on stderr.

Over 400 lines: one algorithm, rosbag2's reindexer.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from io import BytesIO
import os
from pathlib import Path
import struct
import sys
from typing import Any, BinaryIO, Iterator, Sequence
import zlib

from cg_common.exit_codes import EXIT_BAD_INPUT
from cg_recording.bag_format import (bag_metadata, dump_metadata, METADATA_RECORD,
                                     RECORDING_RECORD, RESERVE_NAME, write_metadata_yaml)
from cg_recording.bag_reader import BagError
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd,
                          Footer, Header, Message, MessageIndex, Metadata, MetadataIndex,
                          Schema, Statistics, SummaryOffset)
import yaml

__all__ = ['ORIG_SUFFIX', 'ReindexError', 'ReindexResult', 'finish_in_place',
           'main', 'reindex_bag']

#: The original file is kept as ``<name>.mcap`` + ORIG_SUFFIX.
ORIG_SUFFIX = '.orig'
_MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<HIQ')  # channel id, sequence, log time
#: Records of the data section.
_DATA = frozenset({Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.CHUNK,
                   Opcode.MESSAGE_INDEX, Opcode.ATTACHMENT, Opcode.METADATA})
#: Records that belong to the summary (or end the data section): the scan stops before them.
_SUMMARY = frozenset({Opcode.DATA_END, Opcode.FOOTER, Opcode.CHUNK_INDEX,
                      Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX, Opcode.STATISTICS,
                      Opcode.SUMMARY_OFFSET})


class ReindexError(BagError):
    """The input cannot be reindexed: names the path and the problem (a ``BagError``)."""


@dataclass
class ReindexResult:
    """
    What ``reindex_bag`` did.

    action : 'reindexed' (a new MCAP file and metadata.yaml), 'metadata' (the MCAP was complete,
        metadata.yaml was written) or 'complete' (nothing to do, nothing written).
    mcap_path : the bag's (now complete) MCAP file; original_path : the kept original
        (``<name>.mcap.orig``) when the file was rewritten, else None.
    messages, counts : messages in the bag, in total and per topic; chunks : chunks kept.
    bytes_dropped : bytes of the original after its last complete chunk (B).
    unsaved : (``finish_in_place``) pending messages that did not fit.
    """

    bag_dir: Path
    mcap_path: Path
    action: str
    messages: int
    counts: dict[str, int] = field(default_factory=dict)
    chunks: int = 0
    bytes_dropped: int = 0
    original_path: Path | None = None
    unsaved: int = 0

    def summary_line(self) -> str:
        """One line saying what was done (what ``reindex`` prints)."""
        topics = ', '.join(f'{t} {n}' for t, n in self.counts.items()) or 'no topics'
        if self.action == 'complete':
            return (f'{self.bag_dir}: complete already ({self.messages} messages; summary and '
                    'metadata.yaml present): nothing to do')
        if self.action == 'metadata':
            return (f'{self.bag_dir}: the MCAP file is complete ({self.messages} messages); '
                    'wrote the missing metadata.yaml')
        kept = f'; original kept as {self.original_path.name}' if self.original_path else ''
        return (f'{self.bag_dir}: recovered {self.messages} messages in {self.chunks} complete '
                f'chunks ({topics}); dropped {self.bytes_dropped} bytes after the last complete '
                f'chunk{kept}')


@dataclass
class _Chunk:
    """A complete chunk record of the file and what it holds (not its data)."""

    offset: int
    length: int
    start_ns: int
    end_ns: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    counts: dict[int, int]
    entries: dict[int, list[tuple[int, int]]] | None
    schemas: list[Schema]
    channels: list[Channel]
    index_offsets: dict[int, int] = field(default_factory=dict)
    index_end: int = 0
    regenerate: bool = False


@dataclass
class _Scan:
    """The usable part of an MCAP file: ``cut`` bytes, then the summary is to be appended."""

    path: Path
    size: int
    cut: int = 0
    complete: bool = False
    profile: str = ''
    chunks: list[_Chunk] = field(default_factory=list)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    attachment_indexes: list[AttachmentIndex] = field(default_factory=list)
    recording: dict[str, str] | None = None
    closing: dict[str, str] | None = None
    stopped: str = ''

    def counts(self) -> dict[int, int]:
        out: dict[int, int] = {}
        for c in self.chunks:
            for ch, n in c.counts.items():
                out[ch] = out.get(ch, 0) + n
        return out

    def topic_counts(self) -> dict[str, int]:
        counts = self.counts()
        return {ch.topic: counts.get(i, 0) for i, ch in sorted(self.channels.items())}

    @property
    def messages(self) -> int:
        return sum(self.counts().values())


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == 'zstd':
        import zstandard
        return zstandard.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    if chunk.compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(chunk.data)
    if chunk.compression == '':
        return chunk.data
    raise ValueError(f'unknown chunk compression {chunk.compression!r}')


def _read_chunk(offset: int, body: bytes, keep_entries: bool) -> _Chunk:
    """Parse and check one chunk record body; ValueError if it is corrupt."""
    record = _read_body(Chunk, body)
    try:
        data = _decompress(record)
    except Exception as err:  # noqa: BLE001 - zstd / lz4 errors have no common base
        raise ValueError(f'cannot decompress ({type(err).__name__}: {err})') from err
    if len(data) != record.uncompressed_size:
        raise ValueError(f'{len(data)} bytes uncompressed, the chunk says '
                         f'{record.uncompressed_size}')
    if record.uncompressed_crc and zlib.crc32(data) != record.uncompressed_crc:
        raise ValueError('CRC mismatch')
    counts: dict[int, int] = {}
    entries: dict[int, list[tuple[int, int]]] = {}
    schemas, channels = [], []
    times: list[int] = []
    off, end = 0, len(data)
    while off < end:
        if off + 9 > end:
            raise ValueError(f'record header cut at byte {off} of the chunk')
        opcode, length = _RECORD_HEAD.unpack_from(data, off)
        if off + 9 + length > end:
            raise ValueError(f'record at byte {off} runs past the end of the chunk')
        if opcode == Opcode.MESSAGE:
            channel, _, log_time = _MESSAGE_HEAD.unpack_from(data, off + 9)
            counts[channel] = counts.get(channel, 0) + 1
            times.append(log_time)
            if keep_entries:
                entries.setdefault(channel, []).append((log_time, off))
        elif opcode == Opcode.SCHEMA:
            schemas.append(_read_body(Schema, data[off + 9:off + 9 + length]))
        elif opcode == Opcode.CHANNEL:
            channels.append(_read_body(Channel, data[off + 9:off + 9 + length]))
        off += 9 + length
    if times and (min(times), max(times)) != (record.message_start_time,
                                              record.message_end_time):
        raise ValueError('its message times differ from its header')
    return _Chunk(offset, 9 + len(body), record.message_start_time, record.message_end_time,
                  record.compression, len(record.data), record.uncompressed_size, counts,
                  entries if keep_entries else None, schemas, channels)


def _read_body(record_type: type, body: bytes) -> Any:
    """Parse a record body; ValueError unless it writes back to exactly the same bytes."""
    rec = record_type.read(ReadDataStream(BytesIO(body)))
    out = RecordBuilder()
    rec.write(out)
    if out.end()[9:] != body:
        raise ValueError(f'malformed {record_type.__name__} record')
    return rec


def _scan(path: Path, *, in_place: bool = False) -> _Scan:
    """
    Read ``path`` record by record and decide what to keep (``_Scan.cut``).

    ``in_place``: a last chunk whose message indexes were cut off is dropped (there may be no
    room to write new ones); otherwise its indexes are rebuilt from its messages.
    """
    size = path.stat().st_size
    if size == 0:
        raise ReindexError(f'{path}: empty file (0 bytes): nothing was recorded')
    scan = _Scan(path=path, size=size)
    with open(path, 'rb') as f:
        if f.read(8) != _MAGIC:
            raise ReindexError(f'{path}: not an MCAP file (no MCAP magic at the start)')
        pos = 8
        last: _Chunk | None = None
        closing = (-1, -1)
        known_channels: dict[int, int] = {}  # channel id -> schema id
        known_schemas: set[int] = set()
        while True:
            head = f.read(9)
            if len(head) < 9:
                scan.stopped = 'ends' if not head else 'ends inside a record header'
                break
            opcode, length = _RECORD_HEAD.unpack(head)
            if length > size - pos - 9:
                scan.stopped = f'a record cut short at byte {pos}'
                break
            if pos == 8 and opcode != Opcode.HEADER:
                raise ReindexError(f'{path}: not an MCAP file (first record has opcode '
                                   f'{opcode:#x}, not a header)')
            if opcode in _SUMMARY:
                scan.complete = _has_footer(f, size)
                scan.stopped = 'data section ends'
                break
            body = f.read(length)
            end = pos + 9 + length
            try:
                if opcode == Opcode.MESSAGE_INDEX and last is not None and last.index_end == pos:
                    index = _read_body(MessageIndex, body)
                    if (last.entries or {}).get(index.channel_id) != index.records:
                        raise ValueError('a message index that does not match its chunk')
                    last.index_offsets[index.channel_id] = pos
                    last.index_end = end
                elif opcode == Opcode.MESSAGE_INDEX:
                    raise ValueError('a message index that does not follow its chunk')
                elif opcode == Opcode.HEADER:
                    if pos != 8:
                        raise ValueError('a second header')
                    scan.profile = _read_body(Header, body).profile
                    if scan.profile != 'ros2':
                        raise ReindexError(f'{path}: MCAP profile {scan.profile!r}, expected '
                                           "'ros2' (not a rosbag2 bag)")
                elif opcode == Opcode.CHUNK:
                    try:
                        last = _read_chunk(pos, body, keep_entries=True)
                    except (McapError, ValueError, struct.error, EOFError, OverflowError,
                            MemoryError) as err:
                        scan.stopped = f'a corrupt chunk at byte {pos} ({err})'
                        break
                    for ch in last.channels:
                        known_channels[ch.id] = ch.schema_id
                    known_schemas.update(s.id for s in last.schemas)
                    if not set(last.counts) <= set(known_channels) or \
                            not set(known_channels.values()) <= known_schemas | {0}:
                        scan.stopped = f'a chunk at byte {pos} with unknown channels or schemas'
                        break
                    last.index_end = end
                    if scan.chunks:
                        scan.chunks[-1].entries = None  # only the last chunk may need new indexes
                    scan.chunks.append(last)
                elif opcode == Opcode.METADATA:
                    meta = _read_body(Metadata, body)
                    if meta.name == METADATA_RECORD:
                        # written by close(), after the last chunk (before the last one by older
                        # writers): a new one is written; an earlier one stays unindexed
                        scan.closing = meta.metadata
                        closing = (pos, end)
                    else:
                        if meta.name == RECORDING_RECORD:
                            scan.recording = meta.metadata
                        scan.metadata_indexes.append(MetadataIndex(offset=pos, length=9 + length,
                                                                   name=meta.name))
                elif opcode == Opcode.ATTACHMENT:
                    att = _read_body(Attachment, body)
                    scan.attachment_indexes.append(AttachmentIndex(
                        offset=pos, length=9 + length, log_time=att.log_time,
                        create_time=att.create_time, data_size=len(att.data), name=att.name,
                        media_type=att.media_type))
                elif opcode == Opcode.MESSAGE:
                    raise ReindexError(f'{path}: messages outside chunks (an unchunked '
                                       'MCAP); this tool reindexes chunked files, as rosbag2 '
                                       'and the recorder write them')
                elif opcode == Opcode.SCHEMA:
                    s = _read_body(Schema, body)
                    scan.schemas[s.id] = s
                    known_schemas.add(s.id)
                elif opcode == Opcode.CHANNEL:
                    c = _read_body(Channel, body)
                    scan.channels[c.id] = c
                    known_channels[c.id] = c.schema_id
                elif opcode not in _DATA and opcode < 0x80:  # 0x80-0xff: private records
                    raise ValueError(f'opcode {opcode:#x} has no place in the data section')
            except ReindexError:
                raise
            except (McapError, ValueError, struct.error, EOFError, KeyError, IndexError,
                    OverflowError, MemoryError) as err:
                if opcode == Opcode.HEADER:
                    raise ReindexError(f'{path}: not an MCAP file (malformed header: '
                                       f'{err})') from None
                scan.stopped = f'a malformed record at byte {pos} ({type(err).__name__})'
                break
            pos = end
            scan.cut = pos
    if not scan.profile:
        raise ReindexError(f'{path}: not an MCAP file (ends inside the MCAP header, '
                           f'{size} bytes)')
    if scan.complete:
        scan.cut = size
    elif scan.cut == closing[1]:
        scan.cut = closing[0]  # killed between the rosbag2 record and the summary
    elif last is not None and set(last.index_offsets) != set(last.counts):
        # the last chunk's message indexes are missing or cut off
        if in_place:
            scan.chunks.pop()
            scan.cut = last.offset
            scan.metadata_indexes = [m for m in scan.metadata_indexes if m.offset < last.offset]
            scan.attachment_indexes = [a for a in scan.attachment_indexes
                                       if a.offset < last.offset]
        else:
            last.regenerate = True
            last.index_offsets = {}
            scan.cut = last.offset + last.length
            scan.metadata_indexes = [m for m in scan.metadata_indexes if m.offset < scan.cut]
            scan.attachment_indexes = [a for a in scan.attachment_indexes
                                       if a.offset < scan.cut]
    for c in scan.chunks:
        for s in c.schemas:
            scan.schemas.setdefault(s.id, s)
        for ch in c.channels:
            scan.channels.setdefault(ch.id, ch)
    return scan


def _has_footer(f: BinaryIO, size: int) -> bool:
    """Return True if the file ends with a footer record and the closing magic."""
    if size < 8 + 37:
        return False
    f.seek(size - 37)
    tail = f.read(37)
    return tail[:9] == _RECORD_HEAD.pack(Opcode.FOOTER, 20) and tail[-8:] == _MAGIC


def _times(scan: _Scan) -> tuple[int, int]:
    kept = [c for c in scan.chunks if c.counts]
    if not kept:
        return 0, 0
    return min(c.start_ns for c in kept), max(c.end_ns for c in kept)


def _info(scan: _Scan, custom_data: dict[str, str] | None,
          ros_distro: str | None) -> dict[str, Any]:
    """Return the metadata.yaml mapping of what the scan kept (``bag_format.bag_metadata``)."""
    rec = scan.recording or {}
    if custom_data is None:
        custom_data = _yaml_mapping(rec.get('custom_data', ''))
    if ros_distro is None:
        ros_distro = rec.get('ros_distro') or os.environ.get('ROS_DISTRO', 'jazzy')
    counts = scan.counts()
    topics = []
    for cid, ch in sorted(scan.channels.items()):
        schema = scan.schemas.get(ch.schema_id)
        qos = _yaml_list(ch.metadata.get('offered_qos_profiles', ''))
        topics.append({'name': ch.topic, 'type': schema.name if schema else '', 'qos': qos,
                       'type_hash': ch.metadata.get('topic_type_hash', ''),
                       'count': counts.get(cid, 0)})
    start, end = _times(scan)
    n = sum(counts.values())
    return bag_metadata(file_name=scan.path.name, topics=topics, start_ns=start if n else 0,
                        duration_ns=end - start if n else 0, message_count=n,
                        custom_data=custom_data, ros_distro=ros_distro)


def _yaml_mapping(text: str) -> dict[str, str]:
    try:
        data = yaml.safe_load(text) if text else {}
    except yaml.YAMLError:
        return {}
    return {str(k): str(v) for k, v in data.items()} if isinstance(data, dict) else {}


def _yaml_list(text: str) -> list[dict[str, Any]]:
    try:
        data = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return [d for d in data if isinstance(d, dict)] if isinstance(data, list) else []


def _tail(scan: _Scan, info: dict[str, Any]) -> bytes:
    """
    Return what closes the file when written at ``scan.cut``.

    As ``mcap.writer.Writer`` does on ``finish()`` after ``BagWriter.close`` added the rosbag2
    record: [message indexes of a last chunk that lost its own], Metadata ``rosbag2``, DataEnd,
    then the summary groups, their summary offsets, the footer and the magic.
    """
    pos = scan.cut
    data = RecordBuilder()
    chunk_indexes = []
    for c in scan.chunks:
        offsets, index_length = c.index_offsets, c.index_end - c.offset - c.length
        if c.regenerate:
            offsets = {}
            for channel, entries in (c.entries or {}).items():
                offsets[channel] = pos + data.count
                MessageIndex(channel_id=channel, records=entries).write(data)
            index_length = data.count
        chunk_indexes.append(ChunkIndex(
            message_start_time=c.start_ns, message_end_time=c.end_ns,
            chunk_start_offset=c.offset, chunk_length=c.length, message_index_offsets=offsets,
            message_index_length=index_length, compression=c.compression,
            compressed_size=c.compressed_size, uncompressed_size=c.uncompressed_size))
    meta_offset = pos + data.count
    Metadata(name=METADATA_RECORD, metadata={'serialized_metadata': dump_metadata(info)}).write(
        data)
    metadata_indexes = scan.metadata_indexes + [
        MetadataIndex(offset=meta_offset, length=pos + data.count - meta_offset,
                      name=METADATA_RECORD)]
    DataEnd(0).write(data)
    head = data.end()
    summary_start = pos + len(head)

    start, end = _times(scan)
    stats = Statistics(
        attachment_count=len(scan.attachment_indexes), channel_count=len(scan.channels),
        channel_message_counts=scan.counts(), chunk_count=len(scan.chunks),
        message_count=scan.messages, message_end_time=end, message_start_time=start,
        metadata_count=len(metadata_indexes), schema_count=len(scan.schemas))
    summary = RecordBuilder()
    offsets = []
    groups = [(Opcode.SCHEMA, [s for _, s in sorted(scan.schemas.items())]),
              (Opcode.CHANNEL, [c for _, c in sorted(scan.channels.items())]),
              (Opcode.STATISTICS, [stats]),
              (Opcode.CHUNK_INDEX, chunk_indexes),
              (Opcode.ATTACHMENT_INDEX, scan.attachment_indexes),
              (Opcode.METADATA_INDEX, metadata_indexes)]
    for opcode, records in groups:
        group_start = summary.count
        for rec in records:
            rec.write(summary)
        offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                     group_length=summary.count - group_start))
    summary_offset_start = summary_start + summary.count
    for o in offsets:
        o.write(summary)
    body = summary.end()
    crc = zlib.crc32(body)
    crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, summary_offset_start),
                     crc)
    footer = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
           summary_crc=crc).write(footer)
    return head + body + footer.end() + _MAGIC


def _find_mcap(bag_dir: Path) -> Path:
    if not bag_dir.exists():
        raise ReindexError(f'{bag_dir}: no such bag directory')
    if not bag_dir.is_dir():
        raise ReindexError(f'{bag_dir}: not a directory (give the bag directory that holds '
                           'the .mcap file)')
    found = sorted(bag_dir.glob('*.mcap'))
    if not found:
        raise ReindexError(f'{bag_dir}: no .mcap file in the bag directory')
    if len(found) > 1:
        raise ReindexError(f'{bag_dir}: {len(found)} .mcap files '
                           f'({", ".join(p.name for p in found)}); this tool reindexes '
                           'one-file bags')
    return found[0]


def reindex_bag(bag_dir: str | Path) -> ReindexResult:
    """
    Make the bag in ``bag_dir`` complete (see module docstring); return what was done.

    Raises
    ------
    ReindexError
        (a ``bag_reader.BagError``, a ValueError) unusable input: no such directory, no or
        several .mcap files, an empty file, not MCAP, not the ros2 profile, an unchunked file,
        an earlier ``.orig`` file in the way, or the new file cannot be written (disk full...).
        Nothing of the bag is changed then.

    """
    bag_dir = Path(bag_dir)
    mcap_path = _find_mcap(bag_dir)
    try:
        scan = _scan(mcap_path)
    except OSError as err:
        raise ReindexError(f'{mcap_path}: cannot read ({err.strerror or err})') from None
    meta_path = bag_dir / 'metadata.yaml'
    result = ReindexResult(bag_dir=bag_dir, mcap_path=mcap_path, action='complete',
                           messages=scan.messages, counts=scan.topic_counts(),
                           chunks=len(scan.chunks))
    if scan.complete:
        if not meta_path.is_file():
            info = _closing_info(scan) or _info(scan, None, None)
            _write_yaml(bag_dir, info)
            result.action = 'metadata'
        return result
    orig = mcap_path.with_name(mcap_path.name + ORIG_SUFFIX)
    if orig.exists():
        raise ReindexError(f'{orig} exists already (from an earlier reindex?); move it away '
                           'first')
    info = _info(scan, None, None)
    tmp = mcap_path.with_name(mcap_path.name + '.tmp')
    try:
        with open(mcap_path, 'rb') as src, open(tmp, 'wb') as dst:
            _copy(src, dst, scan.cut)
            dst.write(_tail(scan, info))
            dst.flush()
            os.fsync(dst.fileno())
        try:
            os.link(mcap_path, orig)
        except OSError:
            os.rename(mcap_path, orig)
        os.replace(tmp, mcap_path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise ReindexError(f'{bag_dir}: cannot write the reindexed bag '
                           f'({err.strerror or err}); nothing was changed') from None
    _write_yaml(bag_dir, info)
    (bag_dir / RESERVE_NAME).unlink(missing_ok=True)
    result.action = 'reindexed'
    result.original_path = orig
    result.bytes_dropped = scan.size - scan.cut
    return result


def _closing_info(scan: _Scan) -> dict[str, Any] | None:
    text = (scan.closing or {}).get('serialized_metadata')
    if not text:
        return None
    try:
        info = yaml.safe_load(text)
    except yaml.YAMLError:
        return None
    return info if isinstance(info, dict) else None


def _write_yaml(bag_dir: Path, info: dict[str, Any]) -> None:
    try:
        write_metadata_yaml(bag_dir, info)
    except OSError as err:
        raise ReindexError(f'{bag_dir}: cannot write metadata.yaml '
                           f'({err.strerror or err})') from None


def _copy(src: BinaryIO, dst: BinaryIO, n: int) -> None:
    src.seek(0)
    left = n
    while left:
        block = src.read(min(left, 1 << 20))
        if not block:
            raise OSError(f'{n - left} of {n} bytes read')
        dst.write(block)
        left -= len(block)


def finish_in_place(mcap_path: str | Path, *, custom_data: dict[str, str] | None = None,
                    ros_distro: str | None = None, pending: Sequence[Any] = (),
                    compression: str = 'zstd') -> ReindexResult:
    """
    Cut ``mcap_path`` after its last complete chunk and append the summary there.

    For a writer that ran out of space (``BagWriter.close`` after ENOSPC): no copy is made; a
    last chunk whose message indexes were cut off is dropped too. ``pending`` (Schema, Channel
    and Message records that never reached a complete chunk, in order) are then written as
    chunks of ``RESCUE_CHUNK_BYTES`` with ``compression`` (zstd | lz4 | none), as many as fit
    in the free space beyond what the summary and metadata.yaml need; ``ReindexResult.unsaved``
    counts the messages that did not. Writes metadata.yaml. ``custom_data`` / ``ros_distro``
    default to the recording's start record.

    Raises
    ------
    ReindexError
        The file is not a (ros2) MCAP file.
    OSError
        Writing failed (the file is then as after SIGKILL: run ``reindex_bag`` later).

    """
    mcap_path = Path(mcap_path)
    scan = _scan(mcap_path, in_place=True)
    dropped = scan.size - scan.cut
    unsaved = sum(isinstance(r, Message) for r in pending)
    if not scan.complete:
        with open(mcap_path, 'r+b') as f:
            f.truncate(scan.cut)
            f.seek(scan.cut)
            if unsaved:
                unsaved = _rescue(f, scan, list(pending), compression, custom_data, ros_distro)
            f.write(_tail(scan, _info(scan, custom_data, ros_distro)))
            f.flush()
            os.fsync(f.fileno())
    write_metadata_yaml(mcap_path.parent, _info(scan, custom_data, ros_distro))
    return ReindexResult(bag_dir=mcap_path.parent, mcap_path=mcap_path, action='reindexed',
                         messages=scan.messages, counts=scan.topic_counts(),
                         chunks=len(scan.chunks), bytes_dropped=dropped,
                         unsaved=unsaved)


#: Uncompressed size of the chunks ``finish_in_place`` writes the pending records in (B).
RESCUE_CHUNK_BYTES = 64 * 1024
#: Free space left unused by ``finish_in_place`` besides the estimated need (B).
RESCUE_MARGIN = 8 * 1024
_COMPRESSION = {'zstd': 'zstd', 'lz4': 'lz4', 'none': '', '': ''}


def _rescue(f: BinaryIO, scan: _Scan, pending: list[Any], compression: str,
            custom_data: dict[str, str] | None, ros_distro: str | None) -> int:
    """Write ``pending`` as chunks at ``scan.cut`` while they fit; return the messages left."""
    def need() -> int:
        info = _info(scan, custom_data, ros_distro)
        return (len(_tail(scan, info)) + len(dump_metadata({'rosbag2_bagfile_information': info}))
                + RESCUE_MARGIN)

    st = os.fstatvfs(f.fileno())
    budget = st.f_bavail * st.f_frsize - need()
    per_chunk = 200 + 10 * (len(scan.channels) + 8)  # its chunk index, statistics, metadata
    left = sum(isinstance(r, Message) for r in pending)
    for piece in _pieces(pending):
        data, chunk = _build_chunk(piece, _COMPRESSION.get(compression, 'zstd'), scan.cut)
        if len(data) + per_chunk > budget:
            break
        try:
            f.write(data)
            f.flush()
        except OSError:
            f.truncate(scan.cut)
            f.seek(scan.cut)
            break
        budget -= len(data) + per_chunk
        scan.cut += len(data)
        scan.chunks.append(chunk)
        for s in chunk.schemas:
            scan.schemas.setdefault(s.id, s)
        for c in chunk.channels:
            scan.channels.setdefault(c.id, c)
        left -= sum(chunk.counts.values())
    return left


def _pieces(records: list[Any]) -> Iterator[list[Any]]:
    """Split records into runs of about RESCUE_CHUNK_BYTES that hold at least one message."""
    piece, size = [], 0
    for rec in records:
        piece.append(rec)
        if isinstance(rec, Message):
            size += 31 + len(rec.data)
            if size >= RESCUE_CHUNK_BYTES:
                yield piece
                piece, size = [], 0
    if any(isinstance(r, Message) for r in piece):
        yield piece


def _build_chunk(records: list[Any], compression: str, offset: int) -> tuple[bytes, _Chunk]:
    """Build a chunk record of ``records`` + its message indexes, to be written at ``offset``."""
    rb = RecordBuilder()
    counts: dict[int, int] = {}
    entries: dict[int, list[tuple[int, int]]] = {}
    times: list[int] = []
    for rec in records:
        if isinstance(rec, Message):
            entries.setdefault(rec.channel_id, []).append((rec.log_time, rb.count))
            counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
            times.append(rec.log_time)
        rec.write(rb)
    raw = rb.end()
    if compression == 'zstd':
        import zstandard
        packed = zstandard.compress(raw)
    elif compression == 'lz4':
        import lz4.frame
        packed = lz4.frame.compress(raw)
    else:
        packed = raw
    chunk = Chunk(compression=compression, data=packed, message_start_time=min(times),
                  message_end_time=max(times), uncompressed_crc=zlib.crc32(raw),
                  uncompressed_size=len(raw))
    out = RecordBuilder()
    chunk.write(out)
    length = out.count
    index_offsets = {}
    for channel, e in entries.items():
        index_offsets[channel] = offset + out.count
        MessageIndex(channel_id=channel, records=e).write(out)
    data = out.end()
    return data, _Chunk(
        offset, length, min(times), max(times), compression, len(packed), len(raw), counts,
        None, [r for r in records if isinstance(r, Schema)],
        [r for r in records if isinstance(r, Channel)], index_offsets, offset + len(data))


def main(argv: list[str] | None = None) -> int:
    """Entry point ``reindex BAG_DIR``: repair the bag, print one line; exit code (see above)."""
    parser = argparse.ArgumentParser(prog='reindex', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag_dir', type=Path, help='the bag directory (holds NAME_0.mcap)')
    args = parser.parse_args(argv)
    try:
        result = reindex_bag(args.bag_dir)
    except ReindexError as err:
        print(f'reindex: {err}', file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f'reindex: {result.summary_line()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
