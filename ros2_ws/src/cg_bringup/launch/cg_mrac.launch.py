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
Launch the cg-mrac node graph (full ROS 2 Jazzy install): built from cg_bringup.graph.

    ros2 launch cg_bringup cg_mrac.launch.py [scenario:=fig3_aft] [cg:=0.8] [mode:=realtime]
                                             [record:=/tmp/bag] [mrac:=false] [reference:=false]
                                             [mrac_autostart:=false]
                                             [duration_s:=60.0]

The same description as the pip-path ``supervisor``: ``graph.build_params`` merges the installed
parameter file, the scenario and the overrides into one parameter file that every node gets
(with a new ``run_id``), ``graph.graph_nodes`` lists the nodes and each node's ``on_exit``
policy becomes launch's: ``RESPAWN`` -> ``respawn=True`` with ``respawn_delay`` and
``respawn_max_retries``; ``END_RUN`` / ``STOP_RUN`` -> the launch shuts down when the process
exits (the plant ends the run; the baseline's loss ends it, logged with the reason). With
``record``, the recorder starts first and the plant waits (parameter ``wait_for``) until the
recorder subscribes before step 0. ``reference:=false`` starts no reference node: the
controllers take r from any /reference publisher (your own node). ``end_with_plant:=false``
keeps the other nodes up after the plant has ended the run, until Ctrl-C (the launch test's
launch_testing ends the launch itself, after its checks of the running launch).

Shutdown lines (``[cg_mrac] ...``) say why the launch stops: the plant's verdict when it ends
the run, or the node that ended on its own and what its loss means. The nodes that launch then
stops print nothing more; a recorder that ends uncleanly (killed, crashed) gets its bag
reindexed (``ros2 run cg_recording reindex BAG``, run by the launch), as under the supervisor.
"""
import os
import signal
import subprocess
import tempfile

from cg_bringup import graph
from cg_bringup.supervisor import node_environment, with_run_id
from cg_common import exit_codes
from cg_common.install_paths import find_executable
from cg_common.interfaces import NODE_NAMES
from cg_common.run_source import new_run_id
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, LogInfo, OpaqueFunction,
                            RegisterEventHandler, SetEnvironmentVariable)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    'scenario': ('', 'named scenario (cg_sim.scenario.SCENARIOS); empty: the parameter file'),
    'cg': ('', 'c.g. position at the start, 0 forward .. 1 aft; empty: the scenario value'),
    'mode': ('lockstep', 'time mode: lockstep or realtime'),
    'record': ('', 'bag directory to record to; empty: no recording'),
    'mrac': ('true', 'false runs the baseline alone'),
    'mrac_autostart': ('true', 'false: the MRAC (a lifecycle node) starts configured but '
                       'inactive: disengaged, answering u_ad = 0, until ros2 lifecycle set /mrac '
                       'activate'),
    'reference': ('true', 'false: no reference node, the controllers take r from any '
                  '/reference publisher (your own node)'),
    'duration_s': ('', 'run length in simulation time (s); empty: the scenario value'),
    'end_with_plant': ('true', 'false: the other nodes stay up after the plant has ended the '
                       'run, until Ctrl-C (what the launch test uses)'),
}
_FALSE = ('false', '0', 'no', 'off')


def _seconds(name: str, text: str) -> float | None:
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f'launch argument {name}:={text!r}: expected a number of seconds') \
            from None
    if not 0.0 < value < float('inf'):
        raise ValueError(f'launch argument {name}:={text!r}: must be a finite number > 0')
    return value


def _node(spec: graph.NodeSpec, parameters: list) -> Node:
    respawn = spec.on_exit == graph.RESPAWN
    return Node(package=spec.package, executable=spec.executable, name=spec.name,
                parameters=parameters, remappings=list(spec.remaps), output='screen',
                respawn=respawn, respawn_delay=spec.respawn_delay_s if respawn else None,
                respawn_max_retries=spec.max_respawns if respawn else -1)


def _how(code: int) -> str:
    """``code`` of a process as words: the exit code and its name, or the signal."""
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    names = [n for n in exit_codes.__all__ if getattr(exit_codes, n) == code]
    return f'exit code {code}' + (f', {names[0]}' if names else '')


def _reindex(bag: str) -> str:
    """Reindex the bag of a recorder that ended uncleanly; return the line to log."""
    command = f'ros2 run {graph.RECORDER.package} reindex {bag}'
    try:
        # The reindex executable, not cg_recording.reindex: it needs mcap, a pip package that
        # the launch's Python (the system python3 of a ROS install) may not see.
        done = subprocess.run([str(find_executable(graph.RECORDER.package, 'reindex')), bag],
                              capture_output=True, text=True, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f'reindex of {bag} failed ({err}); run: {command}'
    out = (done.stdout.strip() or done.stderr.strip()).splitlines()
    if done.returncode != 0:
        return f'reindex of {bag} failed: {" ".join(out) or done.returncode}; run: {command}'
    last = out[-1].removeprefix('reindex: ') if out else bag  # the tool names itself
    return f'reindexed ({command}): {last}'


def _on_exit(spec: graph.NodeSpec, record: str, end_with_plant: bool):
    """
    Return the OnProcessExit callback of a node whose exit ends the run (``spec.on_exit``).

    A node that ends while the launch is already shutting down was stopped by it (the run
    ended, Ctrl-C): nothing to say, unless it is the recorder and ended uncleanly, whose bag is
    then reindexed. A node that ends on its own stops the launch, saying why.
    """
    def on_exit(event, context):
        code, how = event.returncode, _how(event.returncode)
        # The recorder closed its bag unless it was killed or crashed.
        unclean = spec is graph.RECORDER and code not in (exit_codes.EXIT_OK,
                                                          exit_codes.EXIT_DISK_FULL)
        reindex = [f'reindexing {record}', _reindex(record)] if unclean else []
        if context.is_shutdown:
            if unclean:
                reindex[0] = f'recorder ended uncleanly ({how}): {reindex[0]}'
            return [LogInfo(msg=f'[cg_mrac] {line}') for line in reindex]
        if spec.on_exit == graph.END_RUN:
            verdict = (f'run complete ({spec.name} {how})' if code == exit_codes.EXIT_OK
                       else f'the {spec.name} ended the run with {how}')
            if not end_with_plant:
                return [LogInfo(msg=f'[cg_mrac] {verdict}; end_with_plant:=false: the other '
                                'nodes stay up until the launch is stopped (Ctrl-C)')]
            reason = f'{verdict}: stopping the other nodes'
        elif spec is graph.RECORDER and code == exit_codes.EXIT_DISK_FULL:
            reason = (f'recorder: the disk of {record} is full ({how}): the run stops; what '
                      'was written is a readable bag')
        elif spec is graph.RECORDER and not unclean:
            reason = f'recorder ended on its own ({how}): the bag is closed; the run stops'
        else:
            reason = f'{spec.name} ended on its own ({how}): {spec.why}'
        return [LogInfo(msg=f'[cg_mrac] {line}') for line in [reason, *reindex]] \
            + [EmitEvent(event=Shutdown(reason=reason))]
    return on_exit


def launch_setup(context, *args, **kwargs):
    """Build the node actions from the graph description and the launch arguments."""
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    plant = graph.plant_spec().name  # the node whose exit ends the run, found by its role
    sets = [f'{plant}.cg_s_start={value["cg"]}'] if value['cg'] else []
    if value['record']:
        sets.append(f'{plant}.wait_for={graph.RECORDER.name}')
    if value['mrac_autostart'].lower() in _FALSE:
        sets.append(f'{NODE_NAMES["mrac"]}.autostart=false')
    params = graph.build_params(
        scenario=value['scenario'] or None, sets=sets, mode=value['mode'],
        duration_s=_seconds('duration_s', value['duration_s']),
        mrac=value['mrac'].lower() not in _FALSE,
        reference=value['reference'].lower() not in _FALSE)
    params = with_run_id(params, params[plant]['ros__parameters'].get('run_id') or new_run_id())
    params_file = graph.write_params(
        params, tempfile.mkdtemp(prefix='cg_mrac_launch_') + '/params.yaml')
    end_with_plant = value['end_with_plant'].lower() not in _FALSE
    env = node_environment()
    actions = [SetEnvironmentVariable(name, env[name]) for name in
               ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
               if env.get(name) and not os.environ.get(name)]
    specs = graph.graph_nodes(params)
    if value['record']:
        specs = [graph.RECORDER] + specs
    for spec in specs:
        parameters = [str(params_file)]
        if spec is graph.RECORDER:
            # Lock-step: the recorder logs receive times on the simulation clock.
            parameters.append({'output_dir': value['record'],
                               'use_sim_time': value['mode'] != 'realtime'})
        node = _node(spec, parameters)
        actions.append(node)
        if spec.on_exit != graph.RESPAWN:
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=_on_exit(spec, value['record'], end_with_plant))))
    return actions


def generate_launch_description():
    """Launch arguments + the graph."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()]
        + [OpaqueFunction(function=launch_setup)])
