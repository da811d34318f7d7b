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
What a console script does before it imports its node or tool: signals are safe from its start.

Each executable's console script is ``<package>.<name>_main:main`` (``plant_node =
cg_plant.plant_node_main:main``), a module that imports nothing but this one, so that its
``main`` runs before numpy, scipy and rclpy are imported (most of a node's start-up). That
``main`` calls ``run_node(load)`` or ``run_tool(load)``; ``load`` imports the node's or tool's
module (``cg_plant.plant_node``) and returns its ``main``.

A node (plant_node, baseline_node, mrac_node, reference_node, recorder): ``run_node`` first gives
SIGINT and SIGTERM a handler that only notes the signal (``stop_signal()``). That handler stays
for the life of the process and is never put back to Python's default, so no signal, however
many and whenever they come, raises KeyboardInterrupt: not in an import, not in ``rclpy.init``,
not in a callback C++ makes into Python while the node is destroyed (there an exception is
``std::terminate``, exit -6). ``cg_common.ros_node.run`` checks the flag before it creates the
node and between spins; a signal before the node's ``main`` ran ends the process at once. Once
``main`` returned, both signals are ignored (the process is exiting). A node ended by a signal
exits 0; a node that ended the run itself keeps its own code (plant: 3, 4; bad parameters: 2).

A tool (supervisor, reindex, replay, analyse, study, demo, paper_repro) keeps Ctrl-C as
KeyboardInterrupt, so a long computation stays interruptible; ``run_tool`` turns an interrupt
that reaches it into one line and exit code 130 (128 + SIGINT) instead of a traceback, also one
during the tool's imports. SIGTERM keeps its default action for the tools (the supervisor
handles both signals itself while it runs the graph).

Not covered: a signal before the console script's ``main`` runs: Python's start-up and the
preamble of the script setuptools generates (it imports ``importlib.metadata``). There SIGINT is
Python's KeyboardInterrupt (a traceback; at the very start, the default action), SIGTERM the
default action (exit -15).
"""
from __future__ import annotations

import faulthandler
import os
import signal
import sys
from typing import Any, Callable, NoReturn

__all__ = ['EXIT_INTERRUPTED', 'STACKS_SIGNAL', 'STOP_SIGNALS', 'STOP_STACKS_AFTER_S',
           'catch_stop_signals', 'run_node', 'run_tool', 'stop_signal']

#: The signals that end a node cleanly.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Exit code of a tool interrupted by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 128 + signal.SIGINT
#: A node prints every thread's Python stack to stderr on this signal and runs on
#: (``faulthandler``; it works while a thread holds the GIL in C code). The supervisor sends it
#: to a node that did not stop in time, before it kills it.
STACKS_SIGNAL = signal.SIGUSR1
#: A node still running this long after its first SIGINT/SIGTERM prints every thread's stack to
#: stderr, once, and runs on: where a node that does not stop hangs, before ``ros2 launch``
#: kills it (SIGTERM after 5 s, which changes nothing here, SIGKILL after 15 s).
STOP_STACKS_AFTER_S = 10.0

#: What ``load`` returns: the node's or tool's ``main`` (its return value is the exit code).
Main = Callable[[], Any]

_received: list[int] = []


def _note(signum: int, _frame: object) -> None:
    if not _received:
        _received.append(signum)
        # faulthandler's own thread: it prints even while the main thread is stuck in C code
        faulthandler.dump_traceback_later(STOP_STACKS_AFTER_S)


def catch_stop_signals() -> None:
    """Let SIGINT and SIGTERM only note the signal, from now on (idempotent)."""
    for signum in STOP_SIGNALS:
        if signal.getsignal(signum) is not _note:
            signal.signal(signum, _note)


def stop_signal() -> int | None:
    """Return the first SIGINT/SIGTERM noted since ``catch_stop_signals``, else None."""
    return _received[0] if _received else None


def _call(main: Main) -> int:
    """Call ``main`` the way a console script does; return its exit code."""
    try:
        code = main()
    except SystemExit as done:
        code = done.code
    if code is None or isinstance(code, int):
        return code or 0
    print(code, file=sys.stderr)  # SystemExit('message'), as sys.exit prints it
    return 1


def _program() -> str:
    return os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else 'cg-mrac'


def run_node(load: Callable[[], Main]) -> NoReturn:
    """
    Catch SIGINT/SIGTERM, then import and run a node (``load()()``); exit with its code.

    SIGINT/SIGTERM only set a flag from here on; one that came before the node's ``main`` ran
    ends the process with exit 0 and a one-line notice, without starting the node.
    STACKS_SIGNAL prints the threads' stacks (``kill -USR1 <pid>``: where a hung node hangs).
    """
    catch_stop_signals()
    faulthandler.register(STACKS_SIGNAL, all_threads=True)
    code = 0
    try:
        main = load() if stop_signal() is None else None
        if main is not None and stop_signal() is None:
            code = _call(main)
        else:
            name = signal.Signals(stop_signal()).name
            print(f'[{_program()}] {name} while starting: not started (exit 0)',
                  file=sys.stderr, flush=True)
    finally:
        for signum in STOP_SIGNALS:  # exiting: a late signal must not become SIG_DFL's kill
            signal.signal(signum, signal.SIG_IGN)
    sys.exit(code)


def run_tool(load: Callable[[], Main]) -> NoReturn:
    """
    Import and run a tool (``load()()``); exit with its code, Ctrl-C is one line and code 130.

    Python's KeyboardInterrupt stays the tool's Ctrl-C; once one reaches this function, SIGINT
    is ignored while the process exits (the second of a launch's two SIGINTs changes nothing).
    """
    try:
        try:
            code = _call(load())
        except KeyboardInterrupt:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            raise
    except KeyboardInterrupt:  # that one, or one more that came before SIG_IGN
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print(f'{_program()}: interrupted', file=sys.stderr, flush=True)
        code = EXIT_INTERRUPTED
    sys.exit(code)
