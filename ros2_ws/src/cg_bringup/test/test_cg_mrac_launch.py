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
launch_testing test of the installed launch file ``cg_mrac.launch.py``: one short recorded run.

``generate_test_description`` includes the real launch file (lock-step, ``duration_s:=2.0``,
``cg:=0.9``, scenario fig3_aft, ``record:=`` a temporary bag, ``end_with_plant:=false``); the
active test waits for the plant's ``run complete`` report (on stderr, where ROS nodes log) and
for its process to end; launch_testing then ends the launch, which stops the other nodes with
SIGINT. After the shutdown: every process exited with ``EXIT_OK`` (cg_common.exit_codes: the
plant gives its own verdict, the others are stopped by launch's SIGINT, which ends a node with
0), and the bag reads back closed, complete, with the plant's ``run complete`` status on
/diagnostics, and equal to the in-process simulation of the same scenario.

Why ``end_with_plant:=false``: launch_testing fails a run whose launch ends before its active
tests have finished ("Processes under test stopped before tests completed"), and by default the
plant's exit ends this launch. The test thread that saw the exit would then race the launch's
own shutdown. With the launch kept up, the active test always ends first; the default (the
plant's end ends the launch, exit 0) is tested under ``ros2 launch`` by tests/test_ros2_launch.py.

Run by ``colcon test`` on a ROS install (the launch_testing_ros pytest plugin collects it through
the ``rostest`` mark; package.xml test_depends on launch_testing and launch_testing_ros), and by
``launch_test FILE``; on the pip path, tests/test_launch_test_file.py runs it both ways with the
real tools of ../shared/ros2-jazzy-tools. The pip path's own venv has no launch / launch_testing
(PyPI has no wheels): there pytest skips this module, saying so, unless ROS_DISTRO is set (a
sourced ROS install), where a missing launch_testing is an error. The file is named
``test_*.py``, not ``*.test.py``: pytest imports a test module by its stem, and ``test_x.test``
is not an importable name (``.test.py`` files are for ament_cmake's ``add_launch_test``).
"""
import os
from pathlib import Path
import tempfile
import unittest

import pytest

try:
    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import IncludeLaunchDescription, SetEnvironmentVariable
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    import launch_testing
    import launch_testing.actions
    import launch_testing.asserts
    import launch_testing_ros  # noqa: F401  (its pytest plugin runs the ``rostest`` mark)
except ImportError as err:
    # Absent, or only a namespace stand-in (the package's own launch/ folder is on sys.path).
    missing = (err.name or '').split('.')[0]
    if missing not in ('ament_index_python', 'launch', 'launch_ros', 'launch_testing',
                       'launch_testing_ros') or os.environ.get('ROS_DISTRO'):
        raise
    pytest.skip(f'{missing} is not installed: launch tests need a ROS 2 install (the Docker '
                'image runs them with colcon test; PyPI has no launch / launch_testing wheels)',
                allow_module_level=True)

from cg_analysis.bag_run import read_bag  # noqa: I100  (after the guarded ROS imports)
from cg_bringup import graph
from cg_common import exit_codes
from cg_common.exit_codes import EXIT_OK
from cg_recording.bag_reader import BagInfo, find_mcap, iter_mcap
from cg_sim.scenario import get_scenario
from cg_sim.simulator import simulate
import numpy as np

#: The launch arguments of the run under test (``record`` is added: a temporary bag).
LAUNCH_ARGUMENTS = {'scenario': 'fig3_aft', 'cg': '0.9', 'mode': 'lockstep',
                    'duration_s': '2.0', 'end_with_plant': 'false'}
#: The same run as a Scenario, for the in-process simulation the bag must equal.
SCENARIO = get_scenario('fig3_aft').replace(duration_s=2.0, plant={'cg_s_start': 0.9})
#: Wall time allowed for the graph to come up (start_timeout_s 60 s) and fly the run.
RUN_TIMEOUT_S = 240.0
PLANT = graph.plant_spec()
#: The processes the launch starts for this run: the graph and the recorder.
EXECUTABLES = {s.executable for s in graph.NODES} | {graph.RECORDER.executable}


def launch_file() -> Path:
    """Return the installed launch file (what ``ros2 launch cg_bringup ...`` runs)."""
    return Path(get_package_share_directory('cg_bringup')) / 'launch' / 'cg_mrac.launch.py'


@pytest.mark.rostest
def generate_test_description():
    """Include the real launch file with a recorder writing to a temporary bag."""
    bag_dir = Path(tempfile.mkdtemp(prefix='cg_mrac_launch_test_')) / 'bag'
    arguments = {**LAUNCH_ARGUMENTS, 'record': str(bag_dir)}
    return LaunchDescription([
        # The nodes log to stderr (rcutils' default), line by line: what proc_output waits on.
        SetEnvironmentVariable('RCUTILS_LOGGING_USE_STDOUT', '0'),
        SetEnvironmentVariable('RCUTILS_LOGGING_BUFFERED_STREAM', '1'),
        IncludeLaunchDescription(PythonLaunchDescriptionSource(str(launch_file())),
                                 launch_arguments=arguments.items()),
        launch_testing.actions.ReadyToTest(),
    ]), {'bag_dir': bag_dir}


class TestTheRun(unittest.TestCase):
    """While the launch runs: the plant completes the run and ends (the launch stays up)."""

    def test_the_plant_reports_run_complete_and_exits(self, proc_output, proc_info):
        proc_output.assertWaitFor(f'run complete: {SCENARIO.n_steps} steps',
                                  process=PLANT.executable, timeout=RUN_TIMEOUT_S,
                                  stream='stderr')
        proc_info.assertWaitForShutdown(process=PLANT.executable, timeout=60.0)


def _code_name(code: int) -> str:
    names = [n for n in exit_codes.__all__ if getattr(exit_codes, n) == code]
    return names[0] if names else 'not a cg-mrac exit code'


@launch_testing.post_shutdown_test()
class TestAfterShutdown(unittest.TestCase):
    """After the launch: exit codes, and the bag the recorder wrote."""

    def test_every_process_of_the_graph_exited_ok(self, proc_info):
        started = {name.rsplit('-', 1)[0] for name in proc_info.process_names()}
        self.assertEqual(started, EXECUTABLES)
        plant = proc_info[PLANT.executable].returncode
        self.assertEqual(plant, EXIT_OK, f'the plant ended the run with {plant} '
                         f'({_code_name(plant)})')
        launch_testing.asserts.assertExitCodes(proc_info, allowable_exit_codes=[EXIT_OK])

    def test_the_bag_reads_back_as_the_in_process_run(self, bag_dir):
        run = read_bag(bag_dir)
        self.assertTrue(run.info.closed_cleanly, run.info.notices)
        self.assertEqual(run.info.notices, [])
        self.assertEqual(run.info.missing, {})
        self.assertEqual(run.info.counts['/plant/applied'], SCENARIO.n_steps)
        self.assertTrue(run.run_id.startswith('run-'), run.run_id)
        want = simulate(SCENARIO)
        for name, values in want.as_arrays().items():
            np.testing.assert_allclose(getattr(run.result, name), values, rtol=0, atol=1e-12,
                                       err_msg=name)

    def test_the_bag_holds_the_plants_run_complete_status(self, bag_dir):
        from rosbags.typesys import get_typestore, Stores

        typestore = get_typestore(Stores.ROS2_JAZZY)
        mcap = find_mcap(bag_dir)
        info = BagInfo(path=Path(bag_dir), mcap_path=mcap, closed_cleanly=False)
        statuses = [(st.level, st.message)
                    for channel, _, data in iter_mcap(mcap, info)
                    if channel.topic == '/diagnostics'
                    for st in typestore.deserialize_cdr(data, channel.type_name).status
                    if st.name == PLANT.name]
        self.assertIn((0, f'run complete: {SCENARIO.n_steps} steps'), statuses)
