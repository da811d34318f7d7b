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
Developer script: the README's tables generated from the code (node parameters, topics).

The parameter table of each node is read from its declarations: the settings dataclasses the
node hands to ``cg_common.ros_params.SettingsParameters`` (``cg_bringup.graph.NODE_PARAMETERS``
for the control graph, ``RecorderSettings`` for the recorder), field by field: default, range,
unit, description and read-only flag (``cg_common.settings.setting_specs``), the same metadata
the nodes build their ROS parameter descriptors from. Nothing is parsed out of docstrings or
source. ``tests/test_doc_tables.py`` checks that the README holds these tables and that the
running nodes declare exactly these parameters, with these ranges. The interface table is read
from ``cg_common.interfaces`` (TOPICS, FIELDS, QOS).

Command line (in the pip path: ``./run.sh exec python -m cg_bringup.doc_tables ...``)::

    python -m cg_bringup.doc_tables                  # print both tables
    python -m cg_bringup.doc_tables --check README.md  # exit 1 and show a diff if stale
    python -m cg_bringup.doc_tables --write README.md  # rewrite the marked sections
"""
from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import difflib
from pathlib import Path
import sys
from typing import Any

from cg_bringup.graph import NODE_PARAMETERS, NODES as GRAPH_NODES, RECORDER
from cg_common import interfaces
from cg_common.rt_settings import RtSettings
from cg_common.settings import setting_specs, SettingSpec
from cg_plant.node_settings import PlantNodeSettings
from cg_plant.plant_settings import PlantSettings
from cg_recording.recorder_settings import RecorderSettings

__all__ = ['MARKERS', 'NODES', 'NodeDeclaration', 'ParameterRow', 'check_readme', 'field_table',
           'interface_table', 'main', 'node_declarations', 'node_parameters', 'parameter_tables',
           'render_readme', 'replace_section']

#: The nodes with a parameter table, in the README's order.
NODES: tuple[str, ...] = (interfaces.NODE_NAMES['plant'], interfaces.NODE_NAMES['baseline'],
                          interfaces.NODE_NAMES['mrac'], interfaces.NODE_NAMES['reference'],
                          interfaces.NODE_NAMES['recorder'])

#: Node name -> the settings dataclasses whose fields are its ROS parameters.
PARAMETERS: dict[str, tuple[type, ...]] = {**NODE_PARAMETERS,
                                           RECORDER.name: (RecorderSettings, RtSettings)}

#: Section name -> (begin marker, end marker): parameters and interfaces in README.md, fields
#: in docs/node_graph.md.
MARKERS: dict[str, tuple[str, str]] = {
    'parameters': ('<!-- BEGIN PARAMETERS -->', '<!-- END PARAMETERS -->'),
    'interfaces': ('<!-- BEGIN INTERFACES -->', '<!-- END INTERFACES -->'),
    'fields': ('<!-- BEGIN FIELDS -->', '<!-- END FIELDS -->'),
}

_DIRECT_FIELDS = {
    'rosgraph_msgs/msg/Clock': '`clock` (builtin_interfaces/Time): simulation time t_k',
    'diagnostic_msgs/msg/DiagnosticArray': '`status[]`: name, level (OK/WARN/ERROR), message, '
                                           'key/values',
}


@dataclass(frozen=True)
class ParameterRow:
    """One ROS parameter of a node, as the README shows it."""

    name: str
    default: str
    range: str  # noqa: A003 (the column's name)
    unit: str
    meaning: str
    mode: str  # 'live' or 'read-only'


@dataclass(frozen=True)
class NodeDeclaration:
    """A node with a parameter table: ROS name, how to run it, the settings it declares."""

    node: str
    package: str
    executable: str
    settings: tuple[type, ...]


def node_declarations() -> list[NodeDeclaration]:
    """Every node of ``NODES`` with its package, executable (``cg_bringup.graph``) and settings."""
    specs = {spec.name: spec for spec in (*GRAPH_NODES, RECORDER)}
    missing = sorted(set(NODES) - set(specs)) + sorted(set(NODES) - set(PARAMETERS))
    if missing:
        raise LookupError(f'no graph node or no parameter declarations for {missing}')
    return [NodeDeclaration(n, specs[n].package, specs[n].executable, PARAMETERS[n])
            for n in NODES]


def _format_number(value: float) -> str:
    return f'{value:g}'


def _format_default(value: Any) -> str:
    if isinstance(value, bool):
        return '`true`' if value else '`false`'
    if isinstance(value, str):
        return f"`'{value}'`" if value else "`''`"
    if isinstance(value, float):
        return f'`{value!r}`'
    if isinstance(value, (list, tuple)):
        return '`[' + ', '.join(repr(v) for v in value) + ']`'
    return f'`{value!r}`'


def _format_range(spec: SettingSpec, default: Any) -> str:
    if isinstance(default, bool):
        return 'true / false'
    if spec.choices is not None:
        return ', '.join(f'`{c}`' for c in spec.choices)
    if isinstance(default, tuple) and spec.item_type is str:
        return 'any list of strings'
    if spec.lo is None and spec.hi is None:
        return 'any' if not isinstance(default, str) else 'any string'
    number = str if isinstance(default, int) else _format_number
    lo = '-inf' if spec.lo is None else number(spec.lo)
    hi = 'inf' if spec.hi is None else number(spec.hi)
    left = '(' if spec.lo_open or spec.lo is None else '['
    text = f'{left}{lo}, {hi}]'
    return ('each in ' + text) if isinstance(default, tuple) else text


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def _settings_rows(settings_cls: type) -> list[ParameterRow]:
    rows = []
    for name, (f, spec) in setting_specs(settings_cls).items():
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        rows.append(ParameterRow(name=name, default=_format_default(default),
                                 range=_format_range(spec, default), unit=spec.unit,
                                 meaning=spec.description,
                                 mode='read-only' if spec.read_only else 'live'))
    return rows


def node_parameters(node: str) -> list[ParameterRow]:
    """Every parameter ``node`` declares, in declaration order (a name declared twice: once)."""
    rows: dict[str, ParameterRow] = {}
    for settings_cls in PARAMETERS[node]:
        for row in _settings_rows(settings_cls):
            rows.setdefault(row.name, row)
    return list(rows.values())


def parameter_tables() -> str:
    """Markdown: one parameter table per node of ``NODES``."""
    parts = ['Parameters of each node, generated from the node declarations '
             '(`python -m cg_bringup.doc_tables --write README.md`). *live*: '
             '`ros2 param set` takes effect on the next sample; *read-only*: set it at start '
             '(`--ros-args -p name:=value` or `--params-file`). Ranges are checked: a value '
             'outside is refused with a reason. A floating-point parameter also takes an '
             'integer (`50` is 50.0); any other type is refused.']
    for entry in node_declarations():
        rows = node_parameters(entry.node)
        parts.append(f'\n**{entry.node}** (`ros2 run {entry.package} {entry.executable}`, '
                     f'node `/{entry.node}`)\n')
        parts.append('| parameter | default | range | unit | meaning | set |')
        parts.append('|---|---|---|---|---|---|')
        for row in rows:
            parts.append(f'| `{row.name}` | {_cell(row.default)} | {_cell(row.range)} | '
                         f'{_cell(row.unit)} | {_cell(row.meaning)} | {row.mode} |')
    return '\n'.join(parts) + '\n'


def _sample_rate_text() -> str:
    dt_s = PlantSettings().dt_s
    return f'1 per sample ({_format_number(1.0 / dt_s)} Hz of sim. time at dt_s = {dt_s:g} s)'


def _diagnostics_rate_text() -> str:
    return f'every {PlantNodeSettings().diagnostics_period_s:g} s of wall time, per node'


def interface_table() -> str:
    """Markdown: topic, type, fields with units, rate, QoS and purpose of every topic."""
    lines = ['Topics of the graph (`cg_common.interfaces`). Data topics carry a '
             '`sensor_msgs/JointState` used as a named vector: `name[i]` = field, '
             '`position[i]` = value in SI units, `header.stamp` = simulation time t_k.', '',
             '| topic | type | fields [unit] | rate | QoS | meaning |',
             '|---|---|---|---|---|---|']
    sample_rate = _sample_rate_text()
    for topic, (type_name, purpose) in interfaces.TOPICS.items():
        if topic in interfaces.FIELD_SPECS:
            fields = ', '.join(f'`{f.name}` [{f.unit}]' for f in interfaces.FIELD_SPECS[topic])
        else:
            fields = _DIRECT_FIELDS.get(type_name, '')
        rate = _diagnostics_rate_text() if type_name.startswith('diagnostic') else sample_rate
        reliability, durability, depth = interfaces.QOS[topic]
        qos_text = f'{reliability}, {durability.replace("_", " ")}, keep last {depth}'
        if topic in interfaces.ADMITTED_TOPICS:
            qos_text += f', liveliness lease {interfaces.GRAPH_LEASE_S} s (graph publishers only)'
        lines.append(f'| `{topic}` | `{type_name}` | {_cell(fields)} | {rate} | {qos_text} | '
                     f'{_cell(purpose)} |')
    return '\n'.join(lines) + '\n'


def field_table() -> str:
    """Markdown: every field of every named-vector topic with its unit and meaning."""
    lines = ['Fields of the named-vector topics (`cg_common.interfaces.FIELD_SPECS`), in '
             '`name` order.', '', '| topic | field | unit | meaning |', '|---|---|---|---|']
    for topic, fields in interfaces.FIELD_SPECS.items():
        for f in fields:
            lines.append(f'| `{topic}` | `{f.name}` | {_cell(f.unit)} | {_cell(f.meaning)} |')
    return '\n'.join(lines) + '\n'


_SECTIONS = {'parameters': parameter_tables, 'interfaces': interface_table, 'fields': field_table}


def replace_section(text: str, section: str, body: str) -> str:
    """``text`` with the lines between the markers of ``section`` replaced by ``body``."""
    begin, end = MARKERS[section]
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < 0 or j < i:
        raise ValueError(f'README has no {begin} ... {end} pair (in this order)')
    return text[:i + len(begin)] + '\n' + body + text[j:]


def render_readme(text: str) -> str:
    """``text`` with every generated section it marks brought up to date (README, node_graph)."""
    present = [name for name, (begin, _) in MARKERS.items() if begin in text]
    if not present:
        begin, end = MARKERS['parameters']
        raise ValueError(f'README has no {begin} ... {end} pair (in this order)')
    for name in present:
        text = replace_section(text, name, _SECTIONS[name]())
    return text


def check_readme(path: Path) -> list[str]:
    """Unified-diff lines between ``path`` and its regenerated text (empty: up to date)."""
    old = path.read_text(encoding='utf-8')
    new = render_readme(old)
    return list(difflib.unified_diff(old.splitlines(), new.splitlines(), str(path),
                                     f'{path} (generated)', lineterm=''))


def main(argv: list[str] | None = None) -> int:
    """Print the tables, or check / rewrite the marked sections of a README."""
    parser = argparse.ArgumentParser(prog='python -m cg_bringup.doc_tables',
                                     description=__doc__.split('\n\n')[0].strip())
    group = parser.add_mutually_exclusive_group()
    group.add_argument('--check', metavar='README', type=Path,
                       help='exit 1 (showing a diff) if the marked sections are stale')
    group.add_argument('--write', metavar='README', type=Path,
                       help='rewrite the marked sections in place')
    args = parser.parse_args(argv)
    if args.check is not None:
        diff = check_readme(args.check)
        if diff:
            print('\n'.join(diff))
            print(f'\n{args.check} is stale: run python -m cg_bringup.doc_tables --write '
                  f'{args.check}', file=sys.stderr)
            return 1
        print(f'{args.check}: parameter and interface tables are up to date')
        return 0
    if args.write is not None:
        old = args.write.read_text(encoding='utf-8')
        new = render_readme(old)
        if new != old:
            args.write.write_text(new, encoding='utf-8')
        print(f'{args.write}: tables {"rewritten" if new != old else "already up to date"}')
        return 0
    print(parameter_tables())
    print(interface_table())
    return 0


if __name__ == '__main__':
    sys.exit(main())
