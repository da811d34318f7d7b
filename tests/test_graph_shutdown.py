"""SIGINT/SIGTERM end every node cleanly; the supervisor forwards signals and reports deaths."""
from __future__ import annotations

import contextlib
import re
import signal
import subprocess
import time
from typing import Iterator

from cg_bringup.graph import build_params, find_executable
from graph_helpers import NodeProcesses, Probe, PROBE_NAME, wait_until
import pytest

pytestmark = pytest.mark.graph

S = 1_000_000_000
#: Each node gets one of the two signals (both are covered in one run).
SIGNALS = {'reference': signal.SIGINT, 'baseline': signal.SIGTERM, 'mrac': signal.SIGINT,
           'plant': signal.SIGTERM}


def test_sigint_and_sigterm_end_every_node_within_2_s_without_traceback(tmp_path):
    params = build_params(duration_s=600.0, sets=[f'plant.wait_for={PROBE_NAME}',
                                                  'plant.mrac_timeout_s=60.0'])
    probe = Probe(('/plant/applied',))
    try:
        with NodeProcesses(params, tmp_path) as graph:
            graph.start_all()
            wait_until(lambda: probe.last_stamp('/plant/applied') >= S // 5, 120,
                       'the graph to run')
            sent = time.monotonic()
            for name, signum in SIGNALS.items():
                graph.signal(name, signum)
            ended = {}
            for name, proc in graph.procs.items():
                proc.wait(timeout=30)
                ended[name] = time.monotonic() - sent
            codes = {name: proc.returncode for name, proc in graph.procs.items()}
            logs = {name: graph.log(name) for name in graph.procs}
    finally:
        probe.close()
    for name in SIGNALS:
        assert codes[name] == 0, (name, logs[name])
        assert 'Traceback' not in logs[name] and 'Error' not in logs[name], logs[name]
        assert ended[name] < 2.0, (name, ended[name])
    assert 'summary: step=' in logs['plant']


@contextlib.contextmanager
def _supervisor(tmp_path, *args: str) -> Iterator[subprocess.Popen]:
    """Run the supervisor with ``args``; kill it at exit if the test left it running."""
    exe = find_executable('cg_bringup', 'supervisor')
    proc = subprocess.Popen([str(exe), '--log-dir', str(tmp_path), *args],
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()


def _read_pids(proc: subprocess.Popen, n: int) -> dict[str, int]:
    pids: dict[str, int] = {}
    while len(pids) < n:
        line = proc.stderr.readline()
        assert line, 'supervisor output ended early'
        m = re.search(r'started (\w+) \(pid (\d+)\)', line)
        if m:
            pids[m.group(1)] = int(m.group(2))
    return pids


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as handle:
            return handle.read().split()[2] != 'Z'
    except FileNotFoundError:
        return False


def test_supervisor_forwards_sigint_and_stops_every_node(tmp_path):
    with _supervisor(tmp_path, '--duration-s', '600', '--set',
                     'plant.mrac_timeout_s=60.0') as sup:
        pids = _read_pids(sup, 4)
        wait_until(lambda: 'all nodes up' in (tmp_path / 'plant.log').read_text(), 120,
                   'the graph to start')
        sup.send_signal(signal.SIGINT)
        code = sup.wait(timeout=30)
        rest = sup.stderr.read()
    assert code == 128 + signal.SIGINT, rest
    assert not [name for name, pid in pids.items() if _alive(pid)]
    for name in pids:
        assert 'Traceback' not in (tmp_path / f'{name}.log').read_text(), name


def test_supervisor_completes_a_short_run(tmp_path):
    with _supervisor(tmp_path, '--scenario', 'fig2_aft', '--duration-s', '0.5') as sup:
        code = sup.wait(timeout=120)
        rest = sup.stderr.read()
    assert code == 0, rest
    assert 'run complete: 500 steps' in rest
    params = (tmp_path / 'params.yaml').read_text()
    assert 'mrac_enabled: false' in params and 'cg_s_start: 1.0' in params
