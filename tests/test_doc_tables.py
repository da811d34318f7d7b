"""
The README's parameter and interface tables and docs/node_graph.md's field table.

The field tables are generated from the one interface schema (``cg_common.interfaces.FIELD_SPECS``)
and read back here, row by row, against it.

``cg_bringup.doc_tables`` builds the tables from the settings dataclasses each node declares; the
README must hold exactly that text. Independently of doc_tables, the real node processes (every
node of the graph and the recorder, started with their defaults) are asked over their ROS
parameter services what they declare: every parameter of every node must be a row of the
README's table for that node, and every row a parameter of the node, with the same default,
range (the descriptor's integer / floating-point range and constraints), unit, description and
read-only flag.
"""
from __future__ import annotations

import ast
import json
import math
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import textwrap

from cg_bringup import doc_tables
from cg_bringup.graph import find_executable, NODES, RECORDER
from cg_common import interfaces
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / 'README.md'
#: Parameters rclpy declares on every node by itself.
ROS_OWN = {'use_sim_time', 'start_type_description_service'}
#: ParameterType values (rcl_interfaces/msg/ParameterType).
BOOL, INTEGER, DOUBLE, STRING, DOUBLE_ARRAY, STRING_ARRAY = 1, 2, 3, 4, 8, 9

CLIENT = textwrap.dedent("""
    import json, sys
    import rclpy
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python
    rclpy.init()
    node = rclpy.create_node('doc_tables_probe')
    out = {}

    def value(msg):
        v = parameter_value_to_python(msg)
        return v if v is None or isinstance(v, (bool, int, float, str)) else list(v)

    def call(client, request):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
        if future.result() is None:
            raise SystemExit(f'no answer from {client.srv_name}')
        return future.result()

    for name in sys.argv[1:]:
        clients = [node.create_client(srv, f'/{name}/{what}') for srv, what in (
            (ListParameters, 'list_parameters'), (DescribeParameters, 'describe_parameters'),
            (GetParameters, 'get_parameters'))]
        if not all(c.wait_for_service(timeout_sec=60.0) for c in clients):
            raise SystemExit(f'node /{name} did not come up')
        lister, describer, getter = clients
        names = list(call(lister, ListParameters.Request()).result.names)
        descriptors = call(describer, DescribeParameters.Request(names=names)).descriptors
        values = call(getter, GetParameters.Request(names=names)).values
        out[name] = {d.name: {'type': d.type, 'read_only': d.read_only,
                              'description': d.description,
                              'constraints': d.additional_constraints,
                              'fp': [[r.from_value, r.to_value] for r in
                                     d.floating_point_range],
                              'int': [[r.from_value, r.to_value] for r in d.integer_range],
                              'value': value(v)}
                     for d, v in zip(descriptors, values)}
    print(json.dumps(out), flush=True)
    node.destroy_node()
    rclpy.shutdown()
""")


def _cells(line: str) -> list[str]:
    r"""Return the cells of a Markdown table row (``\|`` is a ``|`` inside a cell)."""
    parts = re.split(r'(?<!\\)\|', line.strip())[1:-1]
    return [p.strip().replace('\\|', '|') for p in parts]


def readme_tables(text: str) -> dict[str, dict[str, dict[str, str]]]:
    """Node -> parameter -> {default, range, unit, meaning, set}, read from the README."""
    begin, end = doc_tables.MARKERS['parameters']
    section = text[text.index(begin):text.index(end)]
    tables: dict[str, dict[str, dict[str, str]]] = {}
    node = None
    for line in section.splitlines():
        heading = re.match(r'\*\*(\w+)\*\* \(`ros2 run \w+ \w+`, node `/(\w+)`\)', line)
        if heading:
            node = heading.group(2)
            tables[node] = {}
        elif node is not None and line.startswith('| `'):
            name, default, range_, unit, meaning, mode = _cells(line)
            tables[node][name.strip('`')] = {'default': default, 'range': range_, 'unit': unit,
                                             'meaning': meaning, 'set': mode}
    return tables


def test_readme_holds_the_generated_tables() -> None:
    diff = doc_tables.check_readme(README)
    assert not diff, ('README.md differs from the generated tables; run ./run.sh exec python '
                      '-m cg_bringup.doc_tables --write README.md\n' + '\n'.join(diff[:40]))


def test_check_cli_fails_on_a_stale_readme(tmp_path: Path) -> None:
    stale = tmp_path / 'README.md'
    text = doc_tables.render_readme(README.read_text())
    stale.write_text(text.replace('| `gamma_z` |', '| `gamma_zz` |', 1))
    assert doc_tables.main(['--check', str(stale)]) == 1
    assert doc_tables.main(['--write', str(stale)]) == 0
    assert stale.read_text() == text
    assert doc_tables.main(['--check', str(stale)]) == 0


def test_missing_markers_are_an_error() -> None:
    with pytest.raises(ValueError, match='BEGIN PARAMETERS'):
        doc_tables.replace_section('# no markers\n', 'parameters', 'x')


def test_every_node_of_the_graph_and_the_recorder_has_a_table() -> None:
    graph_nodes = [spec.name for spec in (*NODES, RECORDER)]
    assert sorted(doc_tables.NODES) == sorted(graph_nodes)
    tables = readme_tables(README.read_text())
    assert sorted(tables) == sorted(graph_nodes)
    for decl in doc_tables.node_declarations():
        assert list(tables[decl.node]) == [r.name for r in doc_tables.node_parameters(decl.node)]


def test_a_changed_declaration_makes_the_readme_stale(monkeypatch) -> None:
    """The tables come from the settings metadata: change a range there, the check fails."""
    import dataclasses

    from cg_recording.recorder_settings import RecorderSettings

    field = {f.name: f for f in dataclasses.fields(RecorderSettings)}['queue_depth']
    spec = field.metadata['spec']
    monkeypatch.setattr(field, 'metadata', {'spec': dataclasses.replace(spec, hi=5)})
    rows = {r.name: r for r in doc_tables.node_parameters('recorder')}
    assert rows['queue_depth'].range == '[1, 5]'
    diff = doc_tables.check_readme(README)
    assert any(line.startswith('+| `queue_depth` | `10000` | [1, 5] |') for line in diff), diff


def test_interface_table_lists_every_topic_field_unit_and_qos() -> None:
    table = doc_tables.interface_table()
    assert set(interfaces.QOS) == set(interfaces.TOPICS)
    for topic, (type_name, _) in interfaces.TOPICS.items():
        row = next(line for line in table.splitlines() if line.startswith(f'| `{topic}` |'))
        assert f'`{type_name}`' in row
        for field in interfaces.FIELD_SPECS.get(topic, ()):
            assert f'`{field.name}` [{field.unit}]' in row
        reliability, durability, depth = interfaces.QOS[topic]
        assert f'{reliability}, {durability.replace("_", " ")}, keep last {depth}' in row


# --- the interface schema (cg_common.interfaces.FIELD_SPECS) against the docs ---------------

NODE_GRAPH = ROOT / 'docs' / 'node_graph.md'


def _section(text: str, name: str) -> str:
    begin, end = doc_tables.MARKERS[name]
    return text[text.index(begin) + len(begin):text.index(end)]


def test_the_readme_interface_table_has_the_schemas_units() -> None:
    """Read back from README.md, independently of the generator: each topic's [unit] list."""
    section = _section(README.read_text(encoding='utf-8'), 'interfaces')
    for topic, fields in interfaces.FIELD_SPECS.items():
        row = next(line for line in section.splitlines() if line.startswith(f'| `{topic}` |'))
        got = re.findall(r'`(\w+)` \[([^\]]*)\]', _cells(row)[2])
        assert got == [(f.name, f.unit) for f in fields], topic


def test_node_graph_holds_the_generated_field_table() -> None:
    text = NODE_GRAPH.read_text(encoding='utf-8')
    assert doc_tables.render_readme(text) == text, (
        'docs/node_graph.md differs from the generated field table; run ./run.sh exec python '
        '-m cg_bringup.doc_tables --write docs/node_graph.md')


def test_node_graphs_field_rows_are_the_schemas_units_and_meanings() -> None:
    """Read back from docs/node_graph.md: one row per field, its unit and meaning."""
    rows = [_cells(line) for line in _section(NODE_GRAPH.read_text(encoding='utf-8'),
                                              'fields').splitlines()
            if line.startswith('| `')]
    want = [(f'`{topic}`', f'`{f.name}`', f.unit, f.meaning)
            for topic, fields in interfaces.FIELD_SPECS.items() for f in fields]
    assert [tuple(r) for r in rows] == want


def test_node_graphs_topic_table_lists_the_schemas_names_in_order() -> None:
    for line in NODE_GRAPH.read_text(encoding='utf-8').splitlines():
        topic = re.match(r'\| `(/[\w/]+)` \| sensor_msgs/JointState \|', line)
        if topic and topic.group(1) in interfaces.FIELDS:
            names = re.findall(r'`(\w+)`', _cells(line)[2])
            assert tuple(names) == interfaces.FIELDS[topic.group(1)], line


def test_a_changed_unit_makes_the_docs_stale(monkeypatch) -> None:
    fields = list(interfaces.FIELD_SPECS['/mrac/output'])
    i = [f.name for f in fields].index('K_alphadot')
    fields[i] = interfaces.Field('K_alphadot', '1', fields[i].meaning)
    monkeypatch.setitem(interfaces.FIELD_SPECS, '/mrac/output', tuple(fields))
    assert any('`K_alphadot` [1]' in line for line in doc_tables.check_readme(README))
    text = NODE_GRAPH.read_text(encoding='utf-8')
    assert doc_tables.render_readme(text) != text


# --- the running nodes ---------------------------------------------------------------------

#: Start-up overrides (not the defaults, so their values are not compared): the plant waits for
#: a node that never comes (it declares everything and never steps), the recorder needs a bag.
def _overrides(node: str, tmp_path: Path) -> dict[str, str]:
    if node == 'plant':
        return {'wait_for': 'no_such_node', 'start_timeout_s': '120.0'}
    if node == RECORDER.name:
        return {'output_dir': str(tmp_path / 'bag')}
    return {}


def _bounds(constraints: str) -> tuple[float | None, bool, float | None]:
    """(lo, lo_open, hi) from a descriptor's additional_constraints ('> 0, <= 600, finite')."""
    lo = hi = None
    lo_open = False
    for op, number in re.findall(r'(>=|>|<=)\s*([-+\d.e]+)', constraints):
        if op == '<=':
            hi = float(number)
        else:
            lo, lo_open = float(number), op == '>'
    return lo, lo_open, hi


def _check_range(where: str, cell: str, desc: dict) -> None:
    """Check that the README's range cell says what the running node's descriptor says."""
    kind = desc['type']
    if cell == 'true / false':
        assert kind == BOOL, where
        return
    if cell.startswith('`'):
        choices = [c.strip().strip('`') for c in cell.split(',')]
        assert kind == STRING and desc['constraints'] == f'one of {choices}', (where, desc)
        return
    if cell.startswith('any'):
        expected = {'any string': STRING, 'any list of strings': STRING_ARRAY}.get(cell)
        assert expected is None or kind == expected, (where, kind)
        assert not desc['fp'] and not desc['int'], where
        assert _bounds(desc['constraints']) == (None, False, None), (where, desc)
        return
    match = re.fullmatch(r'(each in )?([\[(])([-+\w.]+), ([-+\w.]+)\]', cell)
    assert match, f'{where}: unreadable range {cell!r}'
    each, left, lo_text, hi_text = match.groups()
    assert kind in ((DOUBLE_ARRAY,) if each else (INTEGER, DOUBLE)), (where, kind)
    lo = None if lo_text == '-inf' else float(lo_text)
    hi = None if hi_text == 'inf' else float(hi_text)
    got_lo, got_open, got_hi = _bounds(desc['constraints'])
    assert (got_lo is None, got_hi is None) == (lo is None, hi is None), (where, desc)
    if lo is not None:
        assert got_lo == pytest.approx(lo, rel=1e-5) and got_open == (left == '('), (where, desc)
    if hi is not None:
        assert got_hi == pytest.approx(hi, rel=1e-5), (where, desc)
    ranges = desc['int'] if kind == INTEGER else desc['fp']
    if lo is not None and hi is not None and kind != DOUBLE_ARRAY:
        # ROS enforces it itself (ros2 param describe shows it): the exact bounds
        assert len(ranges) == 1, (where, desc)
        assert ranges[0] == pytest.approx([got_lo, got_hi], rel=1e-12), (where, desc)
    else:
        assert not ranges, (where, desc)


def _default_of(cell: str) -> object:
    text = cell.strip('`')
    if text in ('true', 'false'):
        return text == 'true'
    return ast.literal_eval(text)


def _check_default(where: str, cell: str, value: object) -> None:
    expected = _default_of(cell)
    if isinstance(expected, float):
        assert isinstance(value, float) and math.isclose(value, expected, rel_tol=1e-12), where
    elif isinstance(expected, list) and all(isinstance(v, float) for v in expected):
        assert value == pytest.approx(expected, rel=1e-12), (where, value)
    else:
        assert type(value) is type(expected) and value == expected, (where, value)


@pytest.mark.graph
def test_running_nodes_declare_exactly_the_tabled_parameters(tmp_path: Path) -> None:
    specs = [*NODES, RECORDER]
    procs = []
    try:
        for spec in specs:
            args = [str(find_executable(spec.package, spec.executable)), '--ros-args']
            for key, value in _overrides(spec.name, tmp_path).items():
                args += ['-p', f'{key}:={value}']
            procs.append(subprocess.Popen(args, stdout=subprocess.DEVNULL,
                                          stderr=subprocess.PIPE, text=True,
                                          start_new_session=True))
        probe = subprocess.run([sys.executable, '-c', CLIENT, *(s.name for s in specs)],
                               capture_output=True, text=True, timeout=150)
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        for proc in procs:
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    assert probe.returncode == 0, probe.stderr + ''.join(
        p.stderr.read() for p in procs if p.stderr)
    declared = json.loads(probe.stdout.strip().splitlines()[-1])
    tables = readme_tables(README.read_text())
    for spec in specs:
        node = spec.name
        live = {k: v for k, v in declared[node].items() if k not in ROS_OWN}
        assert sorted(live) == sorted(tables[node]), node
        overridden = _overrides(node, tmp_path)
        for name, desc in live.items():
            row, where = tables[node][name], f'/{node} {name}'
            assert row['set'] == ('read-only' if desc['read_only'] else 'live'), where
            text = row['meaning'] + (f' [{row["unit"]}]' if row['unit'] else '')
            assert desc['description'] == text, where
            _check_range(where, row['range'], desc)
            if name not in overridden:
                _check_default(where, row['default'], desc['value'])
