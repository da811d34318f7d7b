"""
Any number of SIGINT/SIGTERM, at any moment of a node's life, ends it with exit 0, no traceback.

What ``ros2 launch`` does on Ctrl-C: the terminal sends SIGINT to the launch's whole process
group, launch then sends SIGINT to each node again, and SIGTERM after a timeout. Each scenario
starts the installed executables (plant_node, baseline_node, mrac_node, reference_node and the
recorder) with the shipped parameter file, in one process group of their own, and sends one to
three signals 0-50 ms apart: to each node when it reaches a phase of its start (seen from
/proc: the entry point's handler in place, numpy or rclpy loaded, rclpy.init started, its first
log line), or to the whole group and then to each node, at delays after start and while the
graph runs. A signal before the entry point's handler exists (Python's start-up, setuptools'
script preamble) is not covered (``cg_common.entry``).
"""
from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import time
from typing import NamedTuple

from cg_bringup.graph import (default_params_file, find_executable, node_command, NODES,
                              RECORDER)
import pytest

pytestmark = pytest.mark.graph

INT, TERM = signal.SIGINT, signal.SIGTERM
SPECS = {spec.name: spec for spec in (*NODES, RECORDER)}
#: What a crash, an unhandled KeyboardInterrupt or a C++ abort leaves in a node's output.
CRASH_MARKERS = ('Traceback', 'terminate called', 'KeyboardInterrupt')
ANCHOR_TIMEOUT_S = 120.0
EXIT_TIMEOUT_S = 60.0
POLL_S = 0.002
#: A node has fewer threads before rclpy.init (its BLAS pool is limited to 1 thread, BLAS_ENV).
DDS_THREADS = 5
BLAS_ENV = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1'}
#: The log line that shows a node in its spin loop ('running'): the plant has stepped (so every
#: controller and the reference are up), the recorder has its subscriptions.
RUNNING_LINES = {'plant': 'all nodes up', 'recorder': 'recording ', 'baseline': 'ready',
                 'mrac': 'ready', 'reference': 'ready'}


class Scenario(NamedTuple):
    """
    When to signal and what to send.

    ``anchor``: 'handler' (the process catches SIGTERM: the entry point's handler is in place),
    'numpy' / 'rclpy' (that library is mapped: the node module's imports), 'dds' (Fast DDS's
    threads or sockets: rclpy.init has started), 'logged' (the node's first log line:
    constructed), 'running' (the plant stepped, the recorder records).
    ``group``: the first signal goes to the whole process group once every node reached the
    anchor (then each signal after it to each node); else each node gets every signal when it
    reaches the anchor itself. ``signals``: (delay after the anchor or the previous signal (s),
    signal).
    """

    anchor: str
    group: bool
    signals: tuple[tuple[float, int], ...]


SCENARIOS = {
    'each-at-handler-int-int': Scenario('handler', False, ((0.0, INT), (0.0, INT))),
    'each-at-numpy-term-term-int': Scenario('numpy', False,
                                            ((0.0, TERM), (0.01, TERM), (0.01, INT))),
    'each-at-rclpy-int-int': Scenario('rclpy', False, ((0.0, INT), (0.05, INT))),
    'each-in-init-int-int-term': Scenario('rclpy', False,
                                          ((0.15, INT), (0.02, INT), (0.02, TERM))),
    'each-in-init-one-int': Scenario('dds', False, ((0.0, INT),)),
    'each-at-first-log-term-term': Scenario('logged', False, ((0.0, TERM), (0.03, TERM))),
    'group-0.2s-after-start': Scenario('handler', True, ((0.2, INT), (0.0, INT))),
    'group-0.5s-after-start-int-int-term': Scenario('handler', True,
                                                    ((0.5, INT), (0.05, INT), (0.01, TERM))),
    'group-running': Scenario('running', True, ((0.0, INT), (0.02, INT))),
    'group-running-1s-int-int-int': Scenario('running', True,
                                             ((1.0, INT), (0.005, INT), (0.005, INT))),
    'group-running-2s-term-term': Scenario('running', True, ((2.0, TERM), (0.03, TERM))),
}


def _status(pid: int) -> dict[str, str]:
    try:
        text = Path(f'/proc/{pid}/status').read_text()
    except (FileNotFoundError, ProcessLookupError):
        return {}
    return dict(line.split(':', 1) for line in text.splitlines() if ':' in line)


def _ended(pid: int) -> bool:
    """Return True once the process is a zombie (reaped only at the end: its pid stays ours)."""
    return _status(pid).get('State', 'Z').strip().startswith('Z')


def _fd_links(pid: int) -> list[str]:
    links = []
    try:
        for fd in os.listdir(f'/proc/{pid}/fd'):
            try:
                links.append(os.readlink(f'/proc/{pid}/fd/{fd}'))
            except OSError:
                pass
    except OSError:
        pass
    return links


def _reached(name: str, pid: int, anchor: str, log: Path) -> bool:
    if anchor == 'handler':
        caught = int(_status(pid).get('SigCgt', '0').strip() or '0', 16)
        return bool(caught & (1 << (TERM - 1)))
    if anchor == 'dds':  # rclpy.init is starting Fast DDS: its threads or its sockets
        threads = int(_status(pid).get('Threads', '0').strip() or '0')
        return threads >= DDS_THREADS or any(s.startswith('socket:') for s in _fd_links(pid))
    if anchor in ('numpy', 'rclpy'):
        try:
            maps = Path(f'/proc/{pid}/maps').read_text()
        except (FileNotFoundError, ProcessLookupError):
            return False
        return ('numpy' if anchor == 'numpy' else '_rclpy_pybind11') in maps
    text = log.read_text(errors='replace')
    if anchor == 'logged':
        return bool(text.strip())
    return RUNNING_LINES[name] in text


class Graph:
    """The five node processes of one scenario in one new process group."""

    def __init__(self, tmp_path: Path) -> None:
        self.bag = tmp_path / 'bag'
        self.logs = {name: tmp_path / f'{name}.log' for name in SPECS}
        self.procs: dict[str, subprocess.Popen] = {}
        params = default_params_file()
        for name, spec in SPECS.items():
            extra = {'output_dir': str(self.bag)} if spec is RECORDER else None
            with open(self.logs[name], 'w', encoding='utf-8') as out:
                # The first process leads a new group; the others join it (as launch's children
                # share its group, which the terminal signals on Ctrl-C).
                group = next(iter(self.procs.values())).pid if self.procs else 0
                self.procs[name] = subprocess.Popen(
                    node_command(spec, params, extra), stdout=out, stderr=subprocess.STDOUT,
                    process_group=group, env={**os.environ, **BLAS_ENV})
        self.pgid = next(iter(self.procs.values())).pid

    def wait_anchor(self, names: list[str], anchor: str) -> str | None:
        """Return a name in ``names`` that reached ``anchor`` or ended (None: none yet)."""
        for name in names:
            pid = self.procs[name].pid
            if _ended(pid) or _reached(name, pid, anchor, self.logs[name]):
                return name
        return None

    def finish(self) -> tuple[dict[str, int | None], dict[str, str]]:
        """Wait for every process (kill what hangs); return exit codes and outputs."""
        codes: dict[str, int | None] = {}
        for name, proc in self.procs.items():
            try:
                codes[name] = proc.wait(timeout=EXIT_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                codes[name] = None  # did not end: a failure
        self.kill()
        return codes, {name: log.read_text(errors='replace') for name, log in self.logs.items()}

    def kill(self) -> None:
        """SIGKILL and reap what still runs."""
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()


def _send(pid: int, signum: int) -> None:
    try:
        os.kill(pid, signum)
    except ProcessLookupError:
        pass


def _run_each(graph: Graph, sc: Scenario) -> None:
    """Each node gets the scenario's signals from the moment it reaches the anchor."""
    waiting = list(graph.procs)
    due: list[tuple[float, int, int]] = []  # (monotonic time, pid, signal)
    end = time.monotonic() + ANCHOR_TIMEOUT_S
    while waiting or due:
        name = graph.wait_anchor(waiting, sc.anchor)
        while name is not None:
            waiting.remove(name)
            t = time.monotonic()
            for delay, signum in sc.signals:
                t += delay
                due.append((t, graph.procs[name].pid, signum))
            name = graph.wait_anchor(waiting, sc.anchor)
        now = time.monotonic()
        for item in sorted(d for d in due if d[0] <= now):
            _send(item[1], item[2])
            due.remove(item)
        assert now < end, f'timed out waiting for {waiting} to reach {sc.anchor!r}'
        time.sleep(POLL_S)


def _run_group(graph: Graph, sc: Scenario) -> None:
    """Once every node reached the anchor: the first signal to the group, the others to each."""
    waiting = list(graph.procs)
    end = time.monotonic() + ANCHOR_TIMEOUT_S
    while waiting:
        name = graph.wait_anchor(waiting, sc.anchor)
        if name is not None:
            waiting.remove(name)
            continue
        assert time.monotonic() < end, f'timed out waiting for {waiting} to reach {sc.anchor!r}'
        time.sleep(POLL_S)
    for i, (delay, signum) in enumerate(sc.signals):
        time.sleep(delay)
        if i == 0:
            try:
                os.killpg(graph.pgid, signum)
            except ProcessLookupError:
                pass
        else:
            for proc in graph.procs.values():
                _send(proc.pid, signum)


@pytest.mark.parametrize('name', list(SCENARIOS))
def test_signals_end_every_node_with_exit_0_and_no_traceback(name, tmp_path):
    sc = SCENARIOS[name]
    graph = Graph(tmp_path)
    try:
        (_run_group if sc.group else _run_each)(graph, sc)
    finally:
        codes, logs = graph.finish()
    failed = {node: (codes[node], logs[node][-2000:]) for node in SPECS
              if codes[node] != 0 or any(m in logs[node] for m in CRASH_MARKERS)}
    assert not failed, failed
    # The plant's summary goes out at most once, and once whenever the plant was running.
    assert logs['plant'].count('summary: ') <= 1, logs['plant']
    if sc.anchor == 'running':
        assert logs['plant'].count('summary: ') == 1, logs['plant']
    # Nothing half-written: a bag the recorder opened is finalized.
    if graph.bag.exists() or sc.anchor == 'running':
        assert (graph.bag / 'metadata.yaml').is_file(), logs['recorder']


def test_sigusr1_prints_every_thread_stack_and_the_node_runs_on(tmp_path):
    """
    Check that SIGUSR1 (``cg_common.entry.STACKS_SIGNAL``) prints a running node's stacks.

    What the supervisor sends a node that did not stop in time: every thread's Python stack goes
    into the node's log (faulthandler), the node runs on, and a SIGINT still ends it with exit 0.
    """
    from cg_common.entry import STACKS_SIGNAL
    graph = Graph(tmp_path)
    try:
        _run_group(graph, Scenario('running', False, ()))
        for proc in graph.procs.values():
            _send(proc.pid, STACKS_SIGNAL)
        time.sleep(1.0)
        alive = {name: proc.poll() is None for name, proc in graph.procs.items()}
        os.killpg(graph.pgid, INT)
    finally:
        codes, logs = graph.finish()
    assert all(alive.values()), alive
    for name, log in logs.items():
        # faulthandler's dump: each thread's frames, the main thread's spin loop among them.
        assert '(most recent call first)' in log and 'File "' in log, (name, log[-2000:])
        assert codes[name] == 0 and not any(m in log for m in CRASH_MARKERS), (name, log[-2000:])


def test_ctrl_c_while_a_tool_imports_is_one_line_and_exit_130(tmp_path):
    """A tool keeps KeyboardInterrupt for Ctrl-C; at any point it is one line, exit 130."""
    exe = find_executable('cg_bringup', 'supervisor')
    proc = subprocess.Popen([str(exe), '--duration-s', '1', '--log-dir', str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        end = time.monotonic() + ANCHOR_TIMEOUT_S
        while not (_ended(proc.pid) or _reached('supervisor', proc.pid, 'numpy', tmp_path)):
            assert time.monotonic() < end, 'the supervisor never imported numpy'
            time.sleep(POLL_S)
        for _ in range(2):
            _send(proc.pid, INT)
        out, _ = proc.communicate(timeout=EXIT_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + INT, out
    assert out.strip() == 'supervisor: interrupted', out
