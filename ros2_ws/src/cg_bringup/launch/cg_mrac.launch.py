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
                                             [record:=/tmp/bag] [mrac:=false] [duration_s:=60.0]

The same description as the pip-path ``supervisor``: ``graph.build_params`` merges the installed
parameter file, the scenario and the overrides into one parameter file that every node gets, and
``graph.graph_nodes`` lists the nodes. The launch ends when the plant ends the run. With
``record``, the recorder starts first and the plant waits (parameter ``wait_for``) until the
recorder subscribes before step 0.
"""
import tempfile

from cg_bringup import graph
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

ARGUMENTS = {
    'scenario': ('', 'named scenario (cg_bringup.scenario.SCENARIOS); empty: the parameter file'),
    'cg': ('', 'c.g. position at the start, 0 forward .. 1 aft; empty: the scenario value'),
    'mode': ('lockstep', 'time mode: lockstep or realtime'),
    'record': ('', 'bag directory to record to; empty: no recording'),
    'mrac': ('true', 'false runs the baseline alone'),
    'duration_s': ('', 'run length in simulation time (s); empty: the scenario value'),
}


def launch_setup(context, *args, **kwargs):
    """Build the node actions from the graph description and the launch arguments."""
    value = {name: LaunchConfiguration(name).perform(context) for name in ARGUMENTS}
    sets = [f'plant.cg_s_start={value["cg"]}'] if value['cg'] else []
    if value['record']:
        sets.append(f'plant.wait_for={graph.RECORDER.name}')
    params = graph.build_params(
        scenario=value['scenario'] or None, sets=sets, mode=value['mode'],
        duration_s=float(value['duration_s']) if value['duration_s'] else None,
        mrac=value['mrac'].lower() not in ('false', '0', 'no'))
    params_file = graph.write_params(
        params, tempfile.mkdtemp(prefix='cg_mrac_launch_') + '/params.yaml')
    actions = []
    if value['record']:
        actions.append(Node(package=graph.RECORDER.package, executable=graph.RECORDER.executable,
                            name=graph.RECORDER.name, output='screen',
                            parameters=[str(params_file), {'output_dir': value['record']}]))
    for spec in graph.graph_nodes(params):
        node = Node(package=spec.package, executable=spec.executable, name=spec.name,
                    parameters=[str(params_file)], remappings=list(spec.remaps),
                    output='screen')
        actions.append(node)
        if spec.name == graph.NODES[-1].name:  # the plant ends the run
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[EmitEvent(event=Shutdown(reason='run ended'))])))
    return actions


def generate_launch_description():
    """Launch arguments + the graph."""
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, (default, text) in ARGUMENTS.items()]
        + [OpaqueFunction(function=launch_setup)])
