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


"""The console-script prologue: stop signals only noted, a node that does not stop says where."""
import subprocess
import sys

_HANGS = """
import os, signal, time
from cg_common import entry
entry.STOP_STACKS_AFTER_S = 0.3
entry.catch_stop_signals()
os.kill(os.getpid(), signal.SIGINT)
time.sleep(0.05)  # the handler runs here
print('noted', entry.stop_signal(), flush=True)
def stuck_in_teardown():
    time.sleep(1.5)
stuck_in_teardown()
os.kill(os.getpid(), signal.SIGTERM)  # noted as well: nothing raised, no second dump
print('done', entry.stop_signal(), flush=True)
"""


def test_a_node_still_running_after_a_stop_signal_prints_its_stacks_once():
    done = subprocess.run([sys.executable, '-c', _HANGS], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split('\n')[:2] == ['noted 2', 'done 2'], done.stdout
    # faulthandler's dump: every thread, the main one inside the function it is stuck in
    assert done.stderr.count('most recent call first') == 1, done.stderr
    assert 'stuck_in_teardown' in done.stderr, done.stderr


def test_a_node_that_stops_in_time_prints_nothing():
    quick = _HANGS.replace('time.sleep(1.5)', 'pass').replace('0.3', '5.0')
    done = subprocess.run([sys.executable, '-c', quick], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and done.stderr == '', done.stderr
