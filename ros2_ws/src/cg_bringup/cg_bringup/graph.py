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
The one description of the node graph: nodes, executables, parameters, remaps.

Both the launch file (``launch/cg_mrac.launch.py``) and the pip-path ``supervisor`` are built
from this module, so they start the same processes with the same parameter file:

- ``NODES``: the nodes (ROS name, package, executable, remaps, and what happens when the node's
  process ends: ``on_exit``), started in this order; ``RECORDER`` is added first when recording.
  The supervisor, the launch file, the docs' tables and docker/compose.yaml follow this list.
- ``NODE_PARAMETERS``: which settings dataclasses each node declares as ROS parameters.
- ``scenario_params(scenario)``: a ``Scenario`` as the ROS parameter mapping of every node
  (``{node: {'ros__parameters': {...}}}``); ``build_params`` layers a parameter file, a named
  scenario, ``section.key=value`` overrides, mode and duration on top of each other.
- ``node_command(spec, params_file)``: the command line that starts one node.
- ``compose_services()``: the node services of docker/compose.yaml, one per node
  (``python -m cg_bringup.graph --write-compose docker/compose.yaml`` rewrites them).

Over 400 lines: the one description of the node graph.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
import os
from pathlib import Path
import re
from typing import Any, Iterable, Mapping

from cg_baseline.settings import BaselineSettings
from cg_common import install_paths
from cg_common.errors import ParameterError
from cg_common.exit_codes import EXIT_BASELINE_LOST, EXIT_NODE_DIED
from cg_common.install_paths import find_executable
from cg_common.interfaces import GRAPH_NODES, NODE_NAMES
from cg_common.node_settings import RunIdSettings, SampleTimeSettings, StateInputSettings
from cg_common.rt_settings import RtSettings
from cg_common.settings import coerce_value, setting_specs
from cg_common.validation import float_from_text
from cg_mrac.laws import LAWS, MracNodeSettings
from cg_mrac.settings import MracSettings
from cg_plant.node_settings import MODES, PlantNodeSettings, ReferenceNodeSettings
from cg_plant.plant_settings import PlantSettings
from cg_plant.reference import ReferenceSettings
from cg_sim.scenario import get_scenario, Scenario
import yaml

__all__ = ['END_RUN', 'NODES', 'NODE_PARAMETERS', 'PARAMS_FILE_NAME', 'RECORDER', 'RESPAWN',
           'STOP_RUN', 'NodeSpec',
           'build_params', 'compose_services', 'default_params', 'default_params_file',
           'find_executable',
           'find_share_file', 'plant_spec',
           'graph_nodes',
           'load_params', 'node_command', 'render_compose', 'ros_args', 'scenario_params',
           'validate_params', 'write_params']

PARAMS_FILE_NAME = 'cg_mrac.yaml'
_PARAMS_KEY = 'ros__parameters'


#: ``NodeSpec.on_exit``: the node's exit ends the run with the node's own exit code (the plant).
END_RUN = 'end_run'
#: The node is started again after ``respawn_delay_s`` (launch's respawn=True), at most
#: ``max_respawns`` times; then the run goes on without it (``exhausted_code`` 0) or stops.
RESPAWN = 'respawn'
#: The node's exit stops the run with ``exit_code``.
STOP_RUN = 'stop_run'


@dataclass(frozen=True)
class NodeSpec:
    """
    One node of the graph: ROS node name, package, executable, topic remaps, exit policy.

    ``on_exit`` (``END_RUN``, ``RESPAWN``, ``STOP_RUN``) says what the supervisor and the launch
    file do when the node's process ends during a run; ``exit_code`` is the run's exit code
    when a ``STOP_RUN`` node ends, ``exhausted_code`` when a ``RESPAWN`` node has used up its
    respawns (0: the run goes on without it).
    """

    name: str
    package: str
    executable: str
    remaps: tuple[tuple[str, str], ...] = ()
    on_exit: str = STOP_RUN
    exit_code: int = EXIT_NODE_DIED
    respawn_delay_s: float = 0.0
    max_respawns: int = 0
    exhausted_code: int = EXIT_NODE_DIED
    why: str = ''


#: The control graph, in start order (the plant last: it starts the clock). The policies are
#: the documented fault behaviour (docs/faults.md): the plant falls back on u_bl alone while
#: the MRAC is away and takes u_ad back when it answers; r is a function of time, so a
#: restarted reference continues exactly; without u_bl there is no flight: the run ends.
def _spec(role: str, **policy: Any) -> NodeSpec:
    """Return the registry's node ``role`` (name, package, executable) with its exit policy."""
    node = GRAPH_NODES[role]
    return NodeSpec(node.name, node.package, node.executable, **policy)


NODES: tuple[NodeSpec, ...] = (
    _spec('reference', on_exit=RESPAWN,
          respawn_delay_s=0.5, max_respawns=3,
          why='r is a function of time: a restarted reference continues the same command'),
    _spec('baseline', on_exit=STOP_RUN,
          exit_code=EXIT_BASELINE_LOST,
          why='no flight without u_bl: the run ends (baseline lost)'),
    _spec('mrac', on_exit=RESPAWN, respawn_delay_s=1.0,
          max_respawns=3, exhausted_code=0,
          why='the plant flies on u_bl alone meanwhile; the new MRAC starts from zero gains'),
    _spec('plant', on_exit=END_RUN,
          why="the plant owns the run: its exit code is the run's"),
)

#: The bag recorder, started first and stopped last when recording. Not respawned: a second
#: recorder would write a second bag, and the first one with a hole would look complete; the
#: run stops and the bag is reindexed up to the cut (or EXIT_DISK_FULL when the disk is full).
RECORDER = _spec('recorder', on_exit=STOP_RUN,
                 why='a bag with a hole would look complete: the run stops, the bag is reindexed')

#: Node name -> settings dataclasses whose fields are that node's ROS parameters.
NODE_PARAMETERS: dict[str, tuple[type, ...]] = {
    NODE_NAMES['plant']: (PlantSettings, PlantNodeSettings, RunIdSettings, RtSettings),
    NODE_NAMES['baseline']: (BaselineSettings, SampleTimeSettings, StateInputSettings,
                             RunIdSettings, RtSettings),
    NODE_NAMES['mrac']: (MracSettings, MracNodeSettings, SampleTimeSettings, StateInputSettings,
                         RunIdSettings, RtSettings),
    NODE_NAMES['reference']: (ReferenceSettings, ReferenceNodeSettings, SampleTimeSettings,
                              RunIdSettings, RtSettings),
}


def _field_defaults(node: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for cls in NODE_PARAMETERS[node]:
        for name, (f, _) in setting_specs(cls).items():
            out[name] = f.default if f.default is not dataclasses.MISSING else f.default_factory()
    return out


def _ros_value(value: Any) -> Any:
    return [float(v) for v in value] if isinstance(value, (tuple, list)) else value


def scenario_params(scenario: Scenario) -> dict[str, dict[str, dict[str, Any]]]:
    """Every node's ROS parameters for ``scenario`` (the run is the same as ``simulate``)."""
    if scenario.mrac_schedule:
        raise ParameterError(
            f'scenario {scenario.name!r}: mrac_schedule (engage/disengage times) is flown '
            'in-process only (cg_sim.simulate, the study kernel); in the graph, engage and '
            'disengage with ros2 lifecycle set /mrac activate|deactivate')
    dt = {'dt_s': scenario.plant.dt_s}
    plant = dataclasses.asdict(scenario.plant)
    plant.update(duration_s=float(scenario.duration_s), mrac_enabled=scenario.mrac_enabled)
    mrac = dataclasses.asdict(scenario.mrac)
    mrac.update(law=scenario.law, **dt)
    sections = {
        NODE_NAMES['plant']: plant,
        NODE_NAMES['baseline']: {**dataclasses.asdict(scenario.baseline), **dt},
        NODE_NAMES['mrac']: mrac,
        NODE_NAMES['reference']: {**dataclasses.asdict(scenario.reference), **dt},
    }
    return {node: {_PARAMS_KEY: {k: _ros_value(v) for k, v in values.items()}}
            for node, values in sections.items()}


def default_params() -> dict[str, dict[str, dict[str, Any]]]:
    """Return the default Scenario plus the node settings' defaults (cg_mrac.yaml)."""
    params = scenario_params(Scenario())
    for node in NODE_PARAMETERS:
        defaults = {k: _ros_value(v) for k, v in _field_defaults(node).items()}
        params[node][_PARAMS_KEY] = {**defaults, **params[node][_PARAMS_KEY]}
    return params


def _coerce(node: str, key: str, value: Any) -> Any:
    """
    ``value`` in the declared type of ``node``'s parameter ``key`` (``settings.coerce_value``).

    The nodes convert what rcl hands them with the same function (``cg_common.ros_params``), so
    a value the supervisor accepts is one the node accepts.
    """
    defaults = _field_defaults(node)
    if key not in defaults:
        raise ParameterError(f'{node} has no parameter {key!r}; expected one of '
                             f'{sorted(defaults)}')
    return coerce_value(defaults[key], value)


def _yaml_problem(err: yaml.YAMLError) -> str:
    """One line for a YAML error: ``line L, column C: problem`` (1-based, as editors count)."""
    def at(mark: Any) -> str:
        return f'line {mark.line + 1}, column {mark.column + 1}'

    mark, context = getattr(err, 'problem_mark', None), getattr(err, 'context', None)
    problem = getattr(err, 'problem', None) or context or str(err)
    text = ' '.join(str(problem).split())
    if mark is None:
        return text
    line = f'{at(mark)}: {text}'
    context_mark = getattr(err, 'context_mark', None)
    if context and problem != context and context_mark is not None:
        line += f' ({context} at {at(context_mark)})'
    return line


def _read_yaml(path: Path) -> Any:
    """Parse the YAML file ``path``; every failure is a ParameterError naming the file."""
    try:
        with open(path, encoding='utf-8') as handle:
            return yaml.safe_load(handle)
    except FileNotFoundError:
        raise ParameterError(f'{path}: no such parameter file') from None
    except IsADirectoryError:
        raise ParameterError(f'{path}: is a directory, not a parameter file') from None
    except UnicodeDecodeError as err:
        raise ParameterError(f'{path}: not a UTF-8 text file (byte {err.start})') from None
    except OSError as err:
        raise ParameterError(f'{path}: cannot read: {err.strerror or err}') from None
    except yaml.YAMLError as err:
        raise ParameterError(f'{path}: not valid YAML: {_yaml_problem(err)}') from None


def _section_nodes(path: Path, key: Any) -> list[str]:
    """
    Return the graph's nodes that parameter file section ``key`` applies to (as rcl matches).

    ``mrac`` and ``/mrac`` name one node; ``/*`` matches one name level and ``/**`` any number
    (``/**`` every node, ``/**/mrac`` the MRAC in any namespace), as rclpy 7.1.6 does.
    """
    name = str(key)
    name = name if name.startswith('/') else '/' + name
    if '*' not in name:
        nodes = [n for n in NODE_PARAMETERS if '/' + n == name]
    else:
        regex = re.escape(name).replace(re.escape('/**'), r'(/\w+)*').replace(
            re.escape('/*'), r'(/\w+)')
        nodes = [n for n in NODE_PARAMETERS if re.fullmatch(regex, '/' + n)]
    if not nodes:
        what = 'matches no node' if '*' in name else 'is not a node'
        raise ParameterError(f'{path}: section {key!r} {what} of the graph; expected some of '
                             f"{sorted(NODE_PARAMETERS)} or a wildcard such as '/**'")
    return nodes


def load_params(path: str | os.PathLike) -> dict[str, dict[str, dict[str, Any]]]:
    """
    Read a ROS parameter file (``node: {ros__parameters: {...}}``) as every node's parameters.

    Sections are matched to the nodes as rcl does: a node name with or without the leading
    ``/``, or a wildcard (``/**``: every node). A node takes a wildcard section's values for the
    parameters it declares (as a ROS node ignores undeclared overrides); a value no matching node
    declares is refused, and so is an unknown name in a node's own section. Where sections
    overlap, the later one in the file wins, as in rclpy 7.1.6 and rclcpp. Every problem (no
    file, a directory, bad YAML, the wrong layout, unknown names) raises ParameterError naming
    the file.
    """
    path = Path(path)
    data = _read_yaml(path)
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ParameterError(f'{path}: expected a mapping of node names to '
                             f'{{{_PARAMS_KEY}: {{...}}}}; found a {type(data).__name__}')
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for key, section in data.items():
        nodes = _section_nodes(path, key)
        if not isinstance(section, Mapping) or set(section) != {_PARAMS_KEY}:
            found = sorted(map(str, section)) if isinstance(section, Mapping) else section
            raise ParameterError(f'{path}: section {key!r} needs exactly a {_PARAMS_KEY!r} '
                                 f'mapping; found {found!r}')
        values = section[_PARAMS_KEY] or {}
        if not isinstance(values, Mapping):
            raise ParameterError(f'{path}: {key!r}: {_PARAMS_KEY} must be a mapping of names '
                                 f'to values; found {values!r}')
        for name, value in values.items():
            takers = [n for n in nodes if name in _field_defaults(n)]
            if len(nodes) == 1 and '*' not in str(key):
                takers = nodes  # a node's own section: an unknown name is an error (_coerce)
            elif not takers:
                raise ParameterError(f'{path}: section {key!r}: no node it matches ({nodes}) '
                                     f'declares a parameter {name!r}')
            for node in takers:
                try:
                    coerced = _coerce(node, str(name), value)
                except ParameterError as err:
                    raise ParameterError(f'{path}: {err}') from None
                out.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY][str(name)] = coerced
    return out


def _merge(base: Mapping, overlay: Mapping) -> dict:
    out = {node: {_PARAMS_KEY: dict(section[_PARAMS_KEY])} for node, section in base.items()}
    for node, section in overlay.items():
        out.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY].update(section[_PARAMS_KEY])
    return out


def _parse_set(item: str) -> tuple[str, str, Any]:
    key, sep, text = item.partition('=')
    node, dot, name = key.strip().partition('.')
    if not sep or not dot or not name:
        raise ParameterError(f'--set expects node.parameter=value (e.g. mrac.gamma_z=2.0); '
                             f'found {item!r}')
    if node not in NODE_PARAMETERS:
        raise ParameterError(f'--set {item!r}: unknown node {node!r}; expected one of '
                             f'{sorted(NODE_PARAMETERS)}')
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ParameterError(f'--set {item!r}: the value is not valid YAML '
                             f'({_yaml_problem(err)})') from None
    return node, name, _coerce(node, name, value)


def build_params(*, params_file: str | os.PathLike | None = None,
                 scenario: Scenario | str | None = None, sets: Iterable[str] = (),
                 mode: str | None = None, duration_s: float | None = None,
                 mrac: bool | None = None, reference: bool | None = None,
                 run_id: str | None = None) -> dict[str, dict[str, dict[str, Any]]]:
    """
    Build every node's parameters: file, scenario, ``sets``, mode, duration, mrac.

    Parameters
    ----------
    params_file : path, optional
        A ROS parameter file; default ``default_params_file()``.
    scenario : Scenario or str, optional
        A scenario (or the name of one in ``SCENARIOS``) laid over the file.
    sets : iterable of str
        ``node.parameter=value`` overrides (values parsed as YAML).
    mode : {'lockstep', 'realtime'}, optional
        Time mode of the plant.
    duration_s : float, optional
        Run length (s).
    mrac : bool, optional
        False runs the baseline alone (the MRAC node is not started).
    reference : bool, optional
        False runs without the reference node: the controllers take r from any /reference
        publisher (``external_reference``), the plant does not wait for a reference node.
    run_id : str, optional
        The run id every node gets (``cg_common.run_source``); the supervisor and the launch
        file make a new one per run.

    Notes
    -----
    The plant's ``dt_s`` is copied to every node, so the sample time is set in one place. In
    real-time mode the controllers take the newest state only (``newest_state_only``), unless
    ``sets`` say otherwise.

    """
    params = load_params(params_file if params_file is not None else default_params_file())
    if scenario is not None:
        sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
        params = _merge(params, scenario_params(sc))
    plant = NODE_NAMES['plant']
    overlay: dict[str, dict[str, dict[str, Any]]] = {}
    for item in sets:
        node, name, value = _parse_set(item)
        overlay.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY][name] = value
    params = _merge(params, overlay)
    _law_tuning(params, overlay)
    extra: dict[str, Any] = {}
    if mode is not None:
        if mode not in MODES:
            raise ParameterError(f'mode must be one of {list(MODES)}; found {mode!r}')
        extra['mode'] = mode
    if duration_s is not None:
        extra['duration_s'] = float(duration_s)
    if mrac is not None:
        extra['mrac_enabled'] = bool(mrac)
    if reference is not None:
        extra['reference_enabled'] = bool(reference)
    params = _merge(params, {plant: {_PARAMS_KEY: extra}})
    if params[plant][_PARAMS_KEY].get('reference_enabled') is False:
        for node in (NODE_NAMES['baseline'], NODE_NAMES['mrac']):
            params.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]['external_reference'] = True
    if run_id is not None:
        for node in NODE_PARAMETERS:
            params.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]['run_id'] = str(run_id)
    dt = params[plant][_PARAMS_KEY].get('dt_s')
    if dt is not None:
        for node in NODE_PARAMETERS:
            if node != plant:
                params.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]['dt_s'] = dt
    if params[plant][_PARAMS_KEY].get('mode') == 'realtime':
        # Real time: a controller that falls behind acts on the newest state (bounded latency)
        # unless a --set says otherwise.
        for node in (NODE_NAMES['baseline'], NODE_NAMES['mrac']):
            if 'newest_state_only' not in overlay.get(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]:
                params.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]['newest_state_only'] = True
    validate_params(params)
    return params


def _law_tuning(params: dict, overlay: Mapping) -> None:
    """
    Start a law with its own tuning (``LAWS[law].tuning``) where a parameter is the shared default.

    The file lists the shared defaults; a ``--set`` or a value changed in the file wins.
    """
    node = NODE_NAMES['mrac']
    values = params.get(node, {}).get(_PARAMS_KEY, {})
    law = values.get('law', MracNodeSettings().law)
    if law not in LAWS:
        return  # validate_params names the bad law
    shared = MracSettings()
    mine = overlay.get(node, {_PARAMS_KEY: {}})[_PARAMS_KEY]
    for name, value in LAWS[law].tuning.items():
        if name not in mine and values.get(name, getattr(shared, name)) == getattr(shared, name):
            params.setdefault(node, {_PARAMS_KEY: {}})[_PARAMS_KEY][name] = value


def validate_params(params: Mapping) -> None:
    """
    Check every node's values with its settings dataclasses (what the node will check).

    Raises ParameterError naming the node, so a bad ``--set`` fails before anything starts.
    """
    for node, classes in NODE_PARAMETERS.items():
        values = params.get(node, {}).get(_PARAMS_KEY, {})
        for cls in classes:
            mine = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()
                    if k in setting_specs(cls)}
            try:
                cls(**mine)
            except ValueError as err:
                raise ParameterError(f'{node}: {err}') from err


#: Head of the shipped parameter file (``python -m cg_bringup.graph --write-defaults PATH``).
PARAMS_FILE_HEADER = """\
# The one parameter file of the cg-mrac graph (every node reads it; see cg_bringup/graph.py).
# Generated from the settings dataclasses: python -m cg_bringup.graph --write-defaults PATH.
# The supervisor lays --scenario / --set / --mode / --duration-s over it; dt_s is copied from
# the plant to every node.
"""


class _RclDumper(yaml.SafeDumper):
    """YAML as rcl's parameter parser reads it back: text that C reads as a number is quoted."""


def _represent_text(dumper: yaml.SafeDumper, text: str) -> yaml.ScalarNode:
    # PyYAML leaves 1e3 or nan plain (YAML 1.1 strings), which rcl would read as doubles.
    style = "'" if float_from_text(text) is not None else None
    return dumper.represent_scalar('tag:yaml.org,2002:str', text, style=style)


_RclDumper.add_representer(str, _represent_text)


def write_params(params: Mapping, path: str | os.PathLike, header: str = '') -> Path:
    """
    Write ``params`` as a ROS parameter file (after the comment ``header``); return its path.

    Every value reads back in its own type through rcl's parser (text that spells a number is
    quoted; the floats ``validate_params`` passes are normal numbers, which C's strtod reads).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', encoding='utf-8') as handle:
        handle.write(header)
        yaml.dump({node: dict(section) for node, section in params.items()}, handle,
                  Dumper=_RclDumper, sort_keys=False)
    return path


def graph_nodes(params: Mapping) -> list[NodeSpec]:
    """
    List the nodes to start for ``params``, in start order.

    No MRAC when ``plant.mrac_enabled`` is false, no reference node when
    ``plant.reference_enabled`` is false.
    """
    plant = params.get(NODE_NAMES['plant'], {}).get(_PARAMS_KEY, {})
    skip = set()
    if not plant.get('mrac_enabled', True):
        skip.add(NODE_NAMES['mrac'])
    if not plant.get('reference_enabled', True):
        skip.add(NODE_NAMES['reference'])
    return [spec for spec in NODES if spec.name not in skip]


def plant_spec() -> NodeSpec:
    """Return the node whose exit ends the run (``END_RUN``: the plant)."""
    return next(spec for spec in NODES if spec.on_exit == END_RUN)


def find_share_file(name: str) -> Path | None:
    """Return ``share/cg_bringup/config/<name>`` of the install (else the source copy, or None)."""
    return install_paths.find_share_file('cg_bringup', f'config/{name}')


def default_params_file() -> Path:
    """Return the installed ``share/cg_bringup/config/cg_mrac.yaml`` (else the source copy)."""
    found = find_share_file(PARAMS_FILE_NAME)
    if found is None:
        raise FileNotFoundError(f'config/{PARAMS_FILE_NAME} of cg_bringup is neither installed '
                                'nor in the source tree')
    return found


def ros_args(spec: NodeSpec, params_file: str | os.PathLike | None,
             extra_params: Mapping[str, Any] | None = None) -> list[str]:
    """
    Return the ``--ros-args ...`` of ``spec``'s command line.

    The node name, ``--params-file params_file`` (none when None), the remaps and ``-p`` extras.
    """
    args = ['--ros-args', '-r', f'__node:={spec.name}']
    if params_file is not None:
        args += ['--params-file', str(params_file)]
    for src, dst in spec.remaps:
        args += ['-r', f'{src}:={dst}']
    for key, value in (extra_params or {}).items():
        args += ['-p', f'{key}:={_param_text(value)}']
    return args


def node_command(spec: NodeSpec, params_file: str | os.PathLike,
                 extra_params: Mapping[str, Any] | None = None) -> list[str]:
    """Return the command line that starts ``spec`` with ``params_file`` (+ ``-p`` extras)."""
    return [str(find_executable(spec.package, spec.executable)),
            *ros_args(spec, params_file, extra_params)]


def _param_text(value: Any) -> str:
    """One ``-p name:=value`` value as ROS parses it (YAML flow style, one line)."""
    text = yaml.safe_dump(value, default_flow_style=True, width=10 ** 6)
    # safe_dump ends a plain scalar with a document end marker: not part of the value.
    return text.removesuffix('\n...\n').strip()


#: The workspace's install tree in the image (docker/Dockerfile: colcon build in /cg_mrac/ros2_ws).
IMAGE_INSTALL = '/cg_mrac/ros2_ws/install'
#: The lines around the generated node services in docker/compose.yaml.
COMPOSE_MARKERS = ('  # BEGIN GRAPH SERVICES', '  # END GRAPH SERVICES')
_COMPOSE_WIDTH = 92


def _folded(argv: list[str]) -> list[str]:
    """``argv`` as the lines of a folded YAML scalar: flag and value kept together."""
    head = argv[:argv.index('--ros-args') + 3]  # ros2 run PKG EXE --ros-args -r __node:=NAME
    pairs = [' '.join(argv[i:i + 2]) for i in range(len(head), len(argv), 2)]
    lines = [' '.join(head)]
    for pair in pairs:
        if pair.startswith('--params-file') or len(lines[-1]) + 1 + len(pair) > _COMPOSE_WIDTH:
            lines.append(pair)
        else:
            lines[-1] += ' ' + pair
    return lines


def compose_services() -> str:
    """
    Return the node services of docker/compose.yaml (YAML text), one per node of the graph.

    ``RECORDER`` first, then ``NODES`` in start order, each ``ros2 run PKG EXE`` with
    ``ros_args``: the graph's nodes read the installed parameter file; the recorder writes
    /bags/${CG_BAG:-closed_loop} (the ./bags volume), on the simulation clock when the parameter
    file's mode is lock-step (as the supervisor and the launch file run it); the plant (the
    ``END_RUN`` node) flies ${CG_DURATION_S:-200.0} s once the recorder subscribed, and depends
    on every other service. Each service takes the common settings of the ``x-ros`` anchor.
    """
    params_file = f'{IMAGE_INSTALL}/cg_bringup/share/cg_bringup/config/{PARAMS_FILE_NAME}'
    plant = plant_spec()
    lockstep = default_params()[plant.name][_PARAMS_KEY]['mode'] != 'realtime'
    specs = [RECORDER, *NODES]
    blocks = []
    for spec in specs:
        if spec is RECORDER:
            args = ros_args(spec, None, {'output_dir': '/bags/${CG_BAG:-closed_loop}',
                                         'use_sim_time': lockstep})
        elif spec is plant:
            args = ros_args(spec, params_file, {'duration_s': '${CG_DURATION_S:-200.0}',
                                                'wait_for': RECORDER.name})
        else:
            args = ros_args(spec, params_file)
        lines = [f'  {spec.name}:', '    <<: *ros', '    command: >-']
        argv = ['ros2', 'run', spec.package, spec.executable, *args]
        lines += ['      ' + line for line in _folded(argv)]
        if spec is RECORDER:
            lines += ['    volumes:', '      - ../bags:/bags']
        if spec is plant:
            others = ', '.join(s.name for s in specs if s is not plant)
            lines.append(f'    depends_on: [{others}]')
        blocks.append('\n'.join(lines) + '\n')
    return '\n'.join(blocks)


def render_compose(text: str) -> str:
    """``text`` (docker/compose.yaml) with the lines between ``COMPOSE_MARKERS`` regenerated."""
    begin, end = COMPOSE_MARKERS
    i, j = text.find(begin + '\n'), text.find(end + '\n')
    if i < 0 or j < i:
        raise ValueError(f'no {begin.strip()!r} ... {end.strip()!r} lines (in this order)')
    i = text.index('\n', i) + 1
    while i < j and text[i:].startswith('  #'):  # the comments under the begin marker
        i = text.index('\n', i) + 1
    return text[:i] + compose_services() + text[j:]


def main(argv: list[str] | None = None) -> int:
    """``python -m cg_bringup.graph --write-defaults PATH --write-compose PATH``."""
    import argparse

    parser = argparse.ArgumentParser(description='Write what is generated from the graph '
                                     'description: the parameter file (config/cg_mrac.yaml, '
                                     'from the settings dataclasses) and the node services of '
                                     'docker/compose.yaml (from NODES and RECORDER).')
    parser.add_argument('--write-defaults', type=Path, metavar='PATH',
                        help='(re)write the parameter file')
    parser.add_argument('--write-compose', type=Path, metavar='PATH',
                        help='rewrite the generated node services of a compose file')
    args = parser.parse_args(argv)
    if args.write_defaults is None and args.write_compose is None:
        parser.error('give --write-defaults PATH and/or --write-compose PATH')
    if args.write_defaults is not None:
        write_params(default_params(), args.write_defaults, PARAMS_FILE_HEADER)
        print(args.write_defaults)
    if args.write_compose is not None:
        text = args.write_compose.read_text(encoding='utf-8')
        args.write_compose.write_text(render_compose(text), encoding='utf-8')
        print(args.write_compose)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
