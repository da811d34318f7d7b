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
The rosbag2 (Jazzy, version 9) metadata of a one-file MCAP bag, shared by writer and reindex.

``bag_writer.BagWriter`` writes it when a bag is closed, ``reindex`` when it repairs one that was
not: the ``rosbag2_bagfile_information`` mapping (``bag_metadata``), its YAML (``dump_metadata``,
``write_metadata_yaml``), the names of the MCAP Metadata records, the recorder's reserve file and
a publisher's offered QoS (``OfferedQos``).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import yaml

__all__ = ['INFINITE_NS', 'METADATA_RECORD', 'OfferedQos', 'RECORDING_RECORD', 'RESERVE_NAME',
           'bag_metadata', 'dump_metadata', 'dump_yaml', 'write_metadata_yaml']

#: RMW_DURATION_INFINITE in ns (9223372036 s + 854775807 ns).
INFINITE_NS = 2 ** 63 - 1
#: Name of the MCAP Metadata record rosbag2 reads (key ``serialized_metadata``).
METADATA_RECORD = 'rosbag2'
#: Name of the MCAP Metadata record written at the start (``custom_data``, ``ros_distro``).
RECORDING_RECORD = 'cg_bringup.recording'
#: The reserve file in the bag directory (deleted on close; ``reindex`` deletes a leftover one).
RESERVE_NAME = '.cg_bringup_reserve'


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


def dump_yaml(data: Any) -> str:
    """Return ``data`` as block YAML in insertion order (as rosbag2 writes it)."""
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def dump_metadata(info: Mapping[str, Any]) -> str:
    """Return the YAML text of a ``bag_metadata`` mapping (the ``serialized_metadata`` value)."""
    return dump_yaml(dict(info))


def write_metadata_yaml(bag_dir: str | Path, info: Mapping[str, Any]) -> Path:
    """Write ``<bag_dir>/metadata.yaml`` atomically (temp file + rename); return its path."""
    bag_dir = Path(bag_dir)
    path = bag_dir / 'metadata.yaml'
    tmp = bag_dir / 'metadata.yaml.tmp'
    try:
        tmp.write_text(dump_yaml({'rosbag2_bagfile_information': dict(info)}))
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _qos_dict(qos: OfferedQos | Mapping[str, Any]) -> dict[str, Any]:
    return qos.as_yaml_dict() if isinstance(qos, OfferedQos) else dict(qos)


def bag_metadata(*, file_name: str, topics: list[dict[str, Any]], start_ns: int,
                 duration_ns: int, message_count: int, custom_data: dict[str, str],
                 ros_distro: str) -> dict[str, Any]:
    """
    Return the ``rosbag2_bagfile_information`` mapping (version 9) of a one-file MCAP bag.

    ``topics`` holds dicts with keys name, type, qos (list of OfferedQos, or of the mappings
    ``OfferedQos.as_yaml_dict`` returns, as read back from a channel), type_hash, count.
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
                                'offered_qos_profiles': [_qos_dict(q) for q in t['qos']],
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
