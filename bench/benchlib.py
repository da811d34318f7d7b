"""
Shared helpers of the bench suite: an isolated ROS environment, child processes, RSS, the table.

Every benchmark returns a list of :class:`Row`; ``run_all.py`` prints them as one table. Each row
holds a figure, the reference figure measured in the same run, their ratio, the target and
whether it was met. Nothing here imports rclpy, so the orchestrating process stays light.
"""
from __future__ import annotations

from dataclasses import dataclass
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Iterable, Optional, Sequence

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from dds_domain import claim_domain_id  # noqa: E402 (repo root: shared with conftest.py)

__all__ = ['BENCH_DIR', 'REPO_ROOT', 'Row', 'percentile', 'print_table', 'read_json_line',
           'ros_env', 'rss_kb', 'spawn', 'stop', 'wait_json']

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO_ROOT = os.path.dirname(BENCH_DIR)


def ros_env() -> dict[str, str]:
    """
    Environment for child nodes: own domain, localhost discovery, temp ROS_HOME.

    Also sets them in ``os.environ`` so in-process rclpy use (``run_graph``) shares them.
    """
    if 'CG_BENCH_DOMAIN' not in os.environ:
        os.environ['ROS_DOMAIN_ID'] = str(claim_domain_id())
        os.environ['CG_BENCH_DOMAIN'] = os.environ['ROS_DOMAIN_ID']
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        home = tempfile.mkdtemp(prefix='cg_bench_ros_home_')
        os.environ['ROS_HOME'] = home
        os.environ['ROS_LOG_DIR'] = os.path.join(home, 'log')
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    paths = [BENCH_DIR] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p]
    env['PYTHONPATH'] = os.pathsep.join(paths)
    return env


@dataclass
class Row:
    """
    One line of the bench table.

    Attributes
    ----------
    figure : what was measured (with its unit).
    value : the measured number.
    reference : name of the reference measured side by side ('' when none).
    ref_value : the reference's number in the same run (nan when none).
    target : the target as text ('' when none).
    passed : True / False against the target, None when there is no target.
    note : short free text (which executor, how many lost, ...).

    """

    figure: str
    value: float
    reference: str = ''
    ref_value: float = math.nan
    target: str = ''
    passed: Optional[bool] = None
    note: str = ''

    @property
    def ratio(self) -> float:
        """Return value / ref_value (nan when there is no reference)."""
        if not self.ref_value or math.isnan(self.ref_value) or math.isnan(self.value):
            return math.nan
        return self.value / self.ref_value

    def as_dict(self) -> dict:
        """Plain-data form, ratio included."""
        return {'figure': self.figure, 'value': self.value, 'reference': self.reference,
                'ref_value': self.ref_value, 'ratio': self.ratio, 'target': self.target,
                'passed': self.passed, 'note': self.note}


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return '-'
    ax = abs(x)
    if ax >= 1e5:
        return f'{x:,.0f}'
    if ax >= 100:
        return f'{x:,.1f}'
    if ax >= 1:
        return f'{x:.3g}' if ax < 10 else f'{x:.1f}'
    return f'{x:.3g}'


def print_table(rows: Sequence[Row], file=None) -> str:
    """Print ``rows`` as one markdown table and return its text."""
    head = ['figure', 'value', 'reference (same run)', 'ref value', 'ratio', 'target', 'pass',
            'note']
    lines = [head]
    for r in rows:
        verdict = '' if r.passed is None else ('PASS' if r.passed else 'FAIL')
        lines.append([r.figure, _fmt(r.value), r.reference or '-', _fmt(r.ref_value),
                      _fmt(r.ratio), r.target or '-', verdict or '-', r.note])
    widths = [max(len(str(line[i])) for line in lines) for i in range(len(head))]
    out = []
    for j, line in enumerate(lines):
        out.append('| ' + ' | '.join(str(c).ljust(w) for c, w in zip(line, widths)) + ' |')
        if j == 0:
            out.append('|' + '|'.join('-' * (w + 2) for w in widths) + '|')
    text = '\n'.join(out)
    print(text, file=file or sys.stdout, flush=True)
    return text


def percentile(values: Sequence[float], q: float) -> float:
    """Interpolate the q-th percentile linearly (q in 0..100); nan when empty."""
    if not values:
        return math.nan
    xs = sorted(values)
    pos = (len(xs) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(xs) - 1)
    return xs[lo] + (xs[hi] - xs[lo]) * (pos - lo)


def rss_kb(pid: int) -> tuple[int, int]:
    """Return (current RSS, peak RSS) of process ``pid`` in KiB from /proc (0, 0 if gone)."""
    try:
        with open(f'/proc/{pid}/status') as fh:
            text = fh.read()
    except OSError:
        return 0, 0
    vals = {}
    for line in text.splitlines():
        if line.startswith(('VmRSS:', 'VmHWM:')):
            key, val = line.split(':', 1)
            vals[key] = int(val.split()[0])
    return vals.get('VmRSS', 0), vals.get('VmHWM', 0)


def spawn(args: Sequence[str], env: Optional[dict] = None, *, stdout=subprocess.PIPE,
          stderr=subprocess.DEVNULL) -> subprocess.Popen:
    """Start ``args`` as a child process (text mode) with the bench ROS environment."""
    return subprocess.Popen(list(args), env=env or ros_env(), stdout=stdout, stderr=stderr,
                            text=True)


def stop(procs: Iterable[subprocess.Popen], sig: int = signal.SIGINT,
         timeout_s: float = 5.0) -> dict[int, float]:
    """
    Send ``sig`` to each process, wait up to ``timeout_s``, SIGKILL the rest.

    Returns pid -> seconds it took to exit (inf when it had to be killed).
    """
    procs = [p for p in procs if p is not None]
    t0 = time.monotonic()
    for p in procs:
        if p.poll() is None:
            p.send_signal(sig)
    took: dict[int, float] = {}
    for p in procs:
        left = max(0.0, timeout_s - (time.monotonic() - t0))
        try:
            p.wait(timeout=left)
            took[p.pid] = time.monotonic() - t0
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            took[p.pid] = math.inf
    return took


def read_json_line(proc: subprocess.Popen, timeout_s: float) -> Optional[dict]:
    """First stdout line of ``proc`` that parses as a JSON object, or None on timeout / EOF."""
    import selectors
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                continue
            line = proc.stdout.readline()
            if not line:
                return None
            line = line.strip()
            if line.startswith('{'):
                try:
                    return json.loads(line)
                except json.JSONDecodeError:
                    continue
        return None
    finally:
        sel.close()


def wait_json(proc: subprocess.Popen, timeout_s: float) -> dict:
    """Like :func:`read_json_line` but raise with a clear message when nothing came."""
    out = read_json_line(proc, timeout_s)
    if out is None:
        raise RuntimeError(f'process {proc.args!r} printed no JSON result within {timeout_s} s '
                           f'(exit code {proc.poll()})')
    return out
