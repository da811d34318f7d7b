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


"""The one graph description: install tree, parameter file, scenario mapping, launch file."""
from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path
import sys
import types

from cg_bringup import graph
from cg_common.errors import ParameterError
from cg_common.settings import setting_specs
from cg_sim.scenario import Scenario, SCENARIOS
import pytest
import yaml

LAUNCH_FILE = Path(graph.__file__).resolve().parents[1] / 'launch' / 'cg_mrac.launch.py'


def _declared(node: str) -> set[str]:
    return {name for cls in graph.NODE_PARAMETERS[node] for name in setting_specs(cls)}


def test_every_executable_is_in_the_install_tree():
    for spec in graph.NODES + (graph.RECORDER,):
        exe = graph.find_executable(spec.package, spec.executable)
        assert exe.parts[-3:] == ('lib', spec.package, spec.executable)
        assert 'install' in exe.parts


def test_the_parameter_file_drives_every_node():
    path = graph.default_params_file()
    assert 'share/cg_bringup/config' in str(path)
    raw = yaml.safe_load(path.read_text())
    assert set(raw) == set(graph.NODE_PARAMETERS)
    params = graph.load_params(path)
    for node, section in params.items():
        assert set(section['ros__parameters']) <= _declared(node), node
    for spec in graph.graph_nodes(params):
        cmd = graph.node_command(spec, path)
        assert cmd[cmd.index('--params-file') + 1] == str(path)
        assert f'__node:={spec.name}' in cmd


@pytest.mark.parametrize('name', sorted(SCENARIOS))
def test_scenario_params_give_back_the_scenario(name):
    scenario = SCENARIOS[name]
    params = graph.build_params(scenario=scenario)
    p = {node: s['ros__parameters'] for node, s in params.items()}
    sections = {'plant': 'plant', 'baseline': 'baseline', 'mrac': 'mrac',
                'reference': 'reference'}
    rebuilt = {}
    for node, section in sections.items():
        cls = type(getattr(scenario, section))
        rebuilt[section] = cls(**{k: p[node][k] for k in setting_specs(cls)})
    back = Scenario(name=scenario.name, duration_s=p['plant']['duration_s'],
                    law=p['mrac']['law'], mrac_enabled=p['plant']['mrac_enabled'], **rebuilt)
    assert back == scenario
    assert {p[node]['dt_s'] for node in p} == {scenario.plant.dt_s}
    assert [s.name for s in graph.graph_nodes(params)] == (
        ['reference', 'baseline', 'mrac', 'plant'] if scenario.mrac_enabled
        else ['reference', 'baseline', 'plant'])


def test_overrides_and_their_errors():
    params = graph.build_params(scenario='fig3_aft', sets=['mrac.gamma_z=2', 'plant.dt_s=0.002',
                                                           'reference.sequence=[0, 0.05]'],
                                mode='realtime', duration_s=5, mrac=False)
    assert params['mrac']['ros__parameters']['gamma_z'] == 2.0
    assert isinstance(params['mrac']['ros__parameters']['gamma_z'], float)
    assert params['baseline']['ros__parameters']['dt_s'] == 0.002
    assert params['plant']['ros__parameters']['mode'] == 'realtime'
    assert params['plant']['ros__parameters']['mrac_enabled'] is False
    assert params['reference']['ros__parameters']['sequence'] == [0.0, 0.05]
    with pytest.raises(ParameterError, match="unknown node 'mrak'"):
        graph.build_params(sets=['mrak.gamma_z=1.0'])
    with pytest.raises(ParameterError, match="mrac has no parameter 'gama_z'"):
        graph.build_params(sets=['mrac.gama_z=1.0'])
    with pytest.raises(ParameterError, match='node.parameter=value'):
        graph.build_params(sets=['gamma_z=1.0'])
    with pytest.raises(ParameterError, match='mrac: gamma_z must be >= 0.0; found -1.0'):
        graph.build_params(sets=['mrac.gamma_z=-1'])
    with pytest.raises(ParameterError, match='mode must be one of'):
        graph.build_params(mode='fast')


def _stub_launch_modules(monkeypatch) -> dict:
    """
    Install minimal stand-ins for launch / launch_ros (absent on the pip path).

    They record what the launch file builds, so its node list can be compared with the
    supervisor's.
    """
    made: dict = {'nodes': [], 'handlers': []}

    class Action:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class Node(Action):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            made['nodes'].append(kwargs)

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context[self.name]

    modules = {
        'launch': {'LaunchDescription': lambda entities: entities},
        'launch.actions': {n: type(n, (Action,), {}) for n in (
            'DeclareLaunchArgument', 'EmitEvent', 'LogInfo', 'OpaqueFunction',
            'RegisterEventHandler', 'SetEnvironmentVariable')},
        'launch.event_handlers': {'OnProcessExit': type('OnProcessExit', (Action,), {})},
        'launch.events': {'Shutdown': type('Shutdown', (Action,), {})},
        'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration},
        'launch_ros.actions': {'Node': Node},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setitem(sys.modules, 'launch_ros', types.ModuleType('launch_ros'))
    return made


def test_launch_file_starts_what_the_supervisor_starts(monkeypatch):
    made = _stub_launch_modules(monkeypatch)
    spec = importlib.util.spec_from_file_location('cg_mrac_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    entities = module.generate_launch_description()
    declared = {e.kwargs.get('name', e.args[0] if e.args else None) for e in entities
                if type(e).__name__ == 'DeclareLaunchArgument'}
    assert {'scenario', 'cg', 'mode', 'record'} <= declared
    opaque = [e for e in entities if type(e).__name__ == 'OpaqueFunction'][0]
    context = {'scenario': 'cg_drift', 'cg': '0.25', 'mode': 'realtime', 'record': '',
               'mrac': 'true', 'reference': 'true', 'duration_s': '', 'end_with_plant': 'true',
               'mrac_autostart': 'true'}
    actions = opaque.kwargs['function'](context)
    expected = graph.build_params(scenario='cg_drift', sets=['plant.cg_s_start=0.25'],
                                  mode='realtime')
    assert [(n['package'], n['executable'], n['name']) for n in made['nodes']] == [
        (s.package, s.executable, s.name) for s in graph.graph_nodes(expected)]
    files = {n['parameters'][0] for n in made['nodes']}
    assert len(files) == 1  # one parameter file for every node
    loaded = graph.load_params(files.pop())
    run_ids = {section['ros__parameters'].pop('run_id') for section in loaded.values()}
    assert len(run_ids) == 1 and run_ids.pop().startswith('run-')  # one new run id for all
    for section in expected.values():
        assert section['ros__parameters'].pop('run_id') == ''  # the shipped file has none
    assert loaded == expected
    # Each node's exit policy becomes launch's respawn / shutdown.
    for kwargs, spec in zip(made['nodes'], graph.graph_nodes(expected)):
        assert kwargs['respawn'] is (spec.on_exit == graph.RESPAWN)
        if spec.on_exit == graph.RESPAWN:
            assert kwargs['respawn_max_retries'] == spec.max_respawns > 0
            assert kwargs['respawn_delay'] == spec.respawn_delay_s
    handlers = [a for a in actions if type(a).__name__ == 'RegisterEventHandler']
    assert len(handlers) == sum(s.on_exit != graph.RESPAWN for s in graph.graph_nodes(expected))
    # Recording puts the recorder first and makes the plant wait for it.
    made['nodes'].clear()
    opaque.kwargs['function']({**context, 'record': '/tmp/bag'})
    assert made['nodes'][0]['executable'] == graph.RECORDER.executable
    assert {'output_dir': '/tmp/bag', 'use_sim_time': False} in made['nodes'][0]['parameters']
    params = graph.load_params(made['nodes'][1]['parameters'][0])
    assert params['plant']['ros__parameters']['wait_for'] == graph.RECORDER.name
    # Without the reference node the controllers take r from outside publishers.
    made['nodes'].clear()
    opaque.kwargs['function']({**context, 'reference': 'false'})
    assert graph.RECORDER.name not in {n['name'] for n in made['nodes']}
    assert 'reference' not in {n['name'] for n in made['nodes']}
    params = graph.load_params(made['nodes'][0]['parameters'][0])
    assert params['plant']['ros__parameters']['reference_enabled'] is False
    assert params['mrac']['ros__parameters']['external_reference'] is True
    # mrac_autostart:=false: the MRAC starts configured and inactive (its autostart parameter).
    made['nodes'].clear()
    opaque.kwargs['function']({**context, 'mrac_autostart': 'false'})
    params = graph.load_params(made['nodes'][0]['parameters'][0])
    assert params['mrac']['ros__parameters']['autostart'] is False
    assert loaded['mrac']['ros__parameters']['autostart'] is True
    # A bad number names the argument.
    with pytest.raises(ValueError, match='duration_s'):
        opaque.kwargs['function']({**context, 'duration_s': 'abc'})


def test_launch_file_finds_the_plant_by_its_role_not_its_place(monkeypatch):
    # The plant is the END_RUN node (graph.plant_spec()), wherever NODES lists it: with the
    # plant first, recording must still make the plant (and no other node) wait for the
    # recorder, and --cg must still set the plant's c.g.
    made = _stub_launch_modules(monkeypatch)
    plant = graph.plant_spec()
    monkeypatch.setattr(graph, 'NODES',
                        (plant,) + tuple(s for s in graph.NODES if s is not plant))
    spec = importlib.util.spec_from_file_location('cg_mrac_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    opaque = [e for e in module.generate_launch_description()
              if type(e).__name__ == 'OpaqueFunction'][0]
    opaque.kwargs['function']({'scenario': '', 'cg': '0.4', 'mode': 'lockstep',
                               'record': '/tmp/bag', 'mrac': 'true', 'reference': 'true',
                               'duration_s': '1.0', 'end_with_plant': 'true',
                               'mrac_autostart': 'true'})
    assert [n['name'] for n in made['nodes']][:2] == [graph.RECORDER.name, plant.name]
    params = graph.load_params(made['nodes'][1]['parameters'][0])
    assert params[plant.name]['ros__parameters']['wait_for'] == graph.RECORDER.name
    assert params[plant.name]['ros__parameters']['cg_s_start'] == 0.4
    assert all('wait_for' not in section['ros__parameters']
               for node, section in params.items() if node != plant.name)


def test_parameter_descriptors_come_from_the_settings(tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from cg_mrac.settings import MracSettings
    from cg_plant.plant_settings import PlantSettings
    from cg_common.ros_params import SettingsParameters

    context = Context()
    # Overrides that are valid together but not one at a time (t_start beyond the default end).
    rclpy.init(context=context, args=['--ros-args', '-p', 'cg_schedule:=linear',
                                      '-p', 'cg_t_start_s:=400.0', '-p', 'cg_t_end_s:=500.0'])
    try:
        node = rclpy.create_node('descriptor_check', context=context)
        plant = SettingsParameters(node, PlantSettings())
        mrac = SettingsParameters(node, MracSettings())
        assert plant.settings.cg_t_start_s == 400.0 and plant.settings.cg_schedule == 'linear'
        d = node.describe_parameter('gamma_z')
        assert d.floating_point_range[0].from_value == 0.0 and not d.read_only
        assert '[1/(rad^2 s)]' in d.description
        assert node.describe_parameter('dt_s').read_only
        assert node.describe_parameter('seed').integer_range[0].to_value == 2 ** 31 - 1
        assert 'one of' in node.describe_parameter('cg_schedule').additional_constraints
        bad = node.set_parameters([Parameter('gamma_z', value=math.nan)])[0]
        assert not bad.successful and mrac.settings.gamma_z == MracSettings().gamma_z
        bad = node.set_parameters([Parameter('cg_t_end_s', value=100.0)])[0]
        assert not bad.successful and 'cg_t_end_s' in bad.reason  # cross-field, live
        good = node.set_parameters([Parameter('gamma_z', value=2.0)])[0]
        assert good.successful and mrac.settings.gamma_z == 2.0
        fields = {f.name for f in dataclasses.fields(MracSettings)}
        assert fields <= set(node._parameters)  # new MracSettings fields just appear
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_the_shipped_parameter_file_is_the_settings_defaults():
    """config/cg_mrac.yaml is generated: regenerate with python -m cg_bringup.graph."""
    shipped = Path(__file__).resolve().parents[1] / 'config' / 'cg_mrac.yaml'
    assert graph.load_params(shipped) == graph.default_params(), (
        'stale: python -m cg_bringup.graph --write-defaults '
        'ros2_ws/src/cg_bringup/config/cg_mrac.yaml')


def test_real_time_mode_makes_the_controllers_take_the_newest_state_only():
    lockstep = graph.build_params(mode='lockstep')
    realtime = graph.build_params(mode='realtime')
    override = graph.build_params(mode='realtime', sets=['mrac.newest_state_only=false'])
    for node in ('baseline', 'mrac'):
        assert lockstep[node]['ros__parameters']['newest_state_only'] is False
        assert realtime[node]['ros__parameters']['newest_state_only'] is True
    assert override['mrac']['ros__parameters']['newest_state_only'] is False
    assert override['baseline']['ros__parameters']['newest_state_only'] is True


def test_the_recorder_command_line_is_one_copyable_line(tmp_path):
    """-p values without YAML's document end marker; the printed line splits back (shlex)."""
    import shlex

    cmd = graph.node_command(graph.RECORDER, tmp_path / 'params.yaml',
                             {'output_dir': str(tmp_path / 'my bag'), 'use_sim_time': True})
    assert f'output_dir:={tmp_path / "my bag"}' in cmd and 'use_sim_time:=true' in cmd
    assert not any('\n' in part or part.endswith('...') for part in cmd)
    assert shlex.split(shlex.join(cmd)) == cmd


def test_a_number_for_a_string_parameter_is_its_text():
    """--set plant.cpu_affinity=1: YAML reads the number 1, the parameter is text."""
    params = graph.build_params(sets=['plant.cpu_affinity=1', 'mrac.cpu_affinity=0,1'])
    assert params['plant']['ros__parameters']['cpu_affinity'] == '1'
    assert params['mrac']['ros__parameters']['cpu_affinity'] == '0,1'
    with pytest.raises(ParameterError, match='cpu_affinity must be comma-separated CPU numbers'):
        graph.build_params(sets=['plant.cpu_affinity=one'])


def test_a_law_with_its_own_tuning_starts_from_it():
    """--set mrac.law=normalised_nominal: its tuning replaces the file's shared defaults."""
    from cg_mrac.laws import law_settings, LAWS
    own = LAWS['normalised_nominal'].tuning
    assert own  # the law has a tuning of its own
    mrac = graph.build_params(sets=['mrac.law=normalised_nominal'])['mrac']['ros__parameters']
    assert {k: mrac[k] for k in own} == own
    # a --set still wins, and so does a value the file changed
    mrac = graph.build_params(sets=['mrac.law=normalised_nominal',
                                    'mrac.gamma_n=9.0'])['mrac']['ros__parameters']
    assert mrac['gamma_n'] == 9.0 and mrac['epsilon_n'] == own['epsilon_n']
    # the paper law keeps the shared defaults
    mrac = graph.build_params()['mrac']['ros__parameters']
    assert mrac['gamma_n'] == law_settings('paper').gamma_n
    # a scenario carries its law's settings whole
    sc = SCENARIOS['fig3_aft'].replace(law='normalised_nominal')
    assert sc.mrac == law_settings('normalised_nominal')
    mrac = graph.build_params(scenario=sc)['mrac']['ros__parameters']
    assert {k: mrac[k] for k in own} == own
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario(law='normalised_nominal').mrac == sc.mrac
    changed = SCENARIOS['fig3_aft'].replace(law='normalised_nominal', mrac={'gamma_n': 4.0})
    assert changed.mrac == law_settings('normalised_nominal', gamma_n=4.0)
