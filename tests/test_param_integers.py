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
An integer for a floating-point parameter, as ROS users type it (issue 11, item 10).

A real ``mrac_node`` process (started with ``-p gamma_z:=50``, an integer override) and real
SetParameters / GetParameters service calls carrying INTEGER values, as ``ros2 param set /mrac
gamma_z 75`` sends them: the integer is applied as the double 75.0; a string, a bool and an integer
for a bool parameter are still refused as the wrong type, and an out-of-range integer by the
range check.
"""
from __future__ import annotations

import subprocess

from cg_bringup.graph import default_params_file, find_executable
from graph_helpers import Probe, wait_until
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import Parameter

pytestmark = pytest.mark.graph


def _get(probe: Probe, node: str, names: list[str]) -> list:
    response = probe.call(GetParameters, f'/{node}/get_parameters',
                          GetParameters.Request(names=names))
    return list(response.values)


@pytest.fixture(scope='module')
def mrac(tmp_path_factory):
    """Start a real mrac_node with an integer start-up override (``-p gamma_z:=50``); a probe."""
    log = tmp_path_factory.mktemp('param_int') / 'mrac.log'
    cmd = [str(find_executable('cg_mrac', 'mrac_node')), '--ros-args', '-r', '__node:=mrac',
           '--params-file', str(default_params_file()), '-p', 'gamma_z:=50']
    with open(log, 'w', encoding='utf-8') as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    probe = Probe(())
    client = probe.node.create_client(GetParameters, '/mrac/get_parameters')
    try:
        wait_until(lambda: proc.poll() is not None or client.wait_for_service(timeout_sec=0.1),
                   60, 'the mrac node to start')
        if proc.poll() is not None:
            pytest.fail(f'mrac_node exited with {proc.returncode}: '
                        f'{log.read_text(encoding="utf-8")}')
        yield probe
    finally:
        probe.node.destroy_client(client)
        probe.close()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        print(log.read_text(encoding='utf-8'))


def test_an_integer_override_at_start_is_the_double(mrac):
    (value,) = _get(mrac, 'mrac', ['gamma_z'])
    assert value.type == ParameterType.PARAMETER_DOUBLE
    assert value.double_value == 50.0


def test_an_integer_set_request_is_applied_as_a_double(mrac):
    (result,) = mrac.set_parameters('mrac', [Parameter('gamma_z', Parameter.Type.INTEGER, 75)])
    assert result.successful, result.reason
    (value,) = _get(mrac, 'mrac', ['gamma_z'])
    assert (value.type, value.double_value) == (ParameterType.PARAMETER_DOUBLE, 75.0)
    # The range still holds for integers.
    (low,) = mrac.set_parameters('mrac', [Parameter('gamma_z', Parameter.Type.INTEGER, -1)])
    assert not low.successful and 'gamma_z out of range' in low.reason, low.reason
    (value,) = _get(mrac, 'mrac', ['gamma_z'])
    assert value.double_value == 75.0


@pytest.mark.parametrize('name, param', [
    ('gamma_z', Parameter('gamma_z', Parameter.Type.STRING, 'fast')),
    ('gamma_z', Parameter('gamma_z', Parameter.Type.BOOL, True)),
    ('adaptation_enabled', Parameter('adaptation_enabled', Parameter.Type.INTEGER, 1)),
    ('modification', Parameter('modification', Parameter.Type.INTEGER, 3)),
])
def test_other_types_are_still_refused(mrac, name, param):
    (before,) = _get(mrac, 'mrac', [name])
    (result,) = mrac.set_parameters('mrac', [param])
    assert not result.successful
    assert 'type' in result.reason.lower(), result.reason
    (after,) = _get(mrac, 'mrac', [name])
    assert after == before
