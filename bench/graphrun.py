"""
Run the real node graph through the ``supervisor`` and read back what the plant reported.

The plant logs one line ``summary: step=..., steps_per_s=..., latency_p99_us=...`` at shutdown
(``cg_plant.plant_node``); the supervisor writes it to ``<log_dir>/plant.log``. While the graph
runs, ``GraphRun.pids`` maps node name -> pid (from the supervisor's "started ..." lines), so a
caller can sample each node's RSS.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Callable, Optional, Sequence

from benchlib import ros_env

__all__ = ['CpuSampler', 'GraphRun', 'cleanup', 'parse_summary', 'process_cpu_s',
           'run_graph_bench']

_CLK_TCK = os.sysconf('SC_CLK_TCK')


def process_cpu_s(pid: int) -> float:
    """Return the user + system CPU seconds of process ``pid`` (nan when it is gone)."""
    try:
        with open(f'/proc/{pid}/stat') as fh:
            fields = fh.read().rsplit(')', 1)[1].split()
    except OSError:
        return float('nan')
    return (int(fields[11]) + int(fields[12])) / _CLK_TCK


class CpuSampler:
    """
    ``on_running`` callback: CPU seconds of every node over the steady part of a run.

    ``cores()`` is the CPU the nodes used together per wall second between the first sample
    taken ``warmup_s`` after all ``expect`` nodes started and the last sample; divided by the
    plant's steps/s it gives the CPU time per step, a figure the machine's load disturbs far
    less than steps/s.
    """

    def __init__(self, expect: int, warmup_s: float = 6.0) -> None:
        """Sample once ``expect`` nodes run, from ``warmup_s`` after that."""
        self.expect = expect
        self.warmup_s = warmup_s
        self._t_all = None
        self.first: tuple[float, dict[str, float]] | None = None
        self.last: tuple[float, dict[str, float]] | None = None

    def __call__(self, pids: dict[str, int]) -> None:
        """Take one sample of every node's CPU seconds."""
        now = time.monotonic()
        if len(pids) < self.expect:
            return
        if self._t_all is None:
            self._t_all = now
        if now - self._t_all < self.warmup_s:
            return
        cpu = {name: process_cpu_s(pid) for name, pid in pids.items()}
        if any(v != v for v in cpu.values()):  # a node is gone: the run is ending
            return
        if self.first is None:
            self.first = (now, cpu)
        else:
            self.last = (now, cpu)

    def per_node(self) -> dict[str, float]:
        """Node -> CPU seconds per wall second over the sampled window (empty if too short)."""
        if self.first is None or self.last is None or self.last[0] - self.first[0] < 1.0:
            return {}
        dt = self.last[0] - self.first[0]
        return {n: (self.last[1][n] - self.first[1][n]) / dt for n in self.first[1]}

    def cores(self) -> float:
        """CPU seconds per wall second of all nodes together (nan if not measured)."""
        nodes = self.per_node()
        return sum(nodes.values()) if nodes else float('nan')


_STARTED = re.compile(r'started (\w+) \(pid (\d+)\)')


def parse_summary(text: str) -> dict[str, object]:
    """Key/values of the last ``summary:`` line in a plant log (numbers as float)."""
    lines = [ln for ln in text.splitlines() if 'summary:' in ln]
    if not lines:
        return {}
    out: dict[str, object] = {}
    for item in lines[-1].split('summary:', 1)[1].split(','):
        key, sep, value = item.strip().partition('=')
        if not sep:
            continue
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = value
    return out


@dataclass
class GraphRun:
    """Outcome of one supervisor run."""

    code: int
    wall_s: float
    log_dir: Path
    summary: dict[str, object]
    pids: dict[str, int] = field(default_factory=dict)
    stderr: str = ''


def run_graph_bench(*, scenario: str = 'fig3_aft', mode: str = 'lockstep', duration_s: float,
                    sets: Sequence[str] = (), record: Optional[Path] = None,
                    timeout_s: float = 600.0, log_dir: Optional[Path] = None,
                    on_running: Optional[Callable[[dict[str, int]], None]] = None,
                    poll_s: float = 1.0, extra_env: Optional[dict] = None) -> GraphRun:
    """
    Run one scenario through ``python -m cg_bringup.supervisor`` and wait for it.

    Keywords, each as in the supervisor's command line where it has the option:

    scenario : ``--scenario`` of the supervisor's command line.
    mode : ``--mode``.
    duration_s : ``--duration-s``.
    sets : one ``--set`` each.
    record : ``--record`` (a bag there is removed first); None: no recording.
    timeout_s : wall-time limit (s), passed on as ``--timeout-s``.
    log_dir : node logs; default a fresh temp directory.
    on_running : called every ``poll_s`` seconds with node name -> pid while the graph runs.
    poll_s : see ``on_running``.
    extra_env : environment additions (e.g. ``bench_lockstep.executor_env()``).

    """
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix='cg_bench_graph_'))
    env = ros_env()
    env.update(extra_env or {})
    cmd = [sys.executable, '-m', 'cg_bringup.supervisor', '--scenario', scenario,
           '--mode', mode, '--duration-s', str(duration_s), '--log-dir', str(log_dir),
           '--timeout-s', str(timeout_s)]
    if os.environ.get('CG_BENCH_PARAMS'):  # ab_tree: the tree's own parameter file
        cmd += ['--params', os.environ['CG_BENCH_PARAMS']]
    for item in sets:
        cmd += ['--set', item]
    if record is not None:
        if record.exists():
            shutil.rmtree(record)
        cmd += ['--record', str(record)]
    pids: dict[str, int] = {}
    err_lines: list[str] = []
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)

    def read_err() -> None:
        for line in proc.stderr:
            err_lines.append(line)
            m = _STARTED.search(line)
            if m:
                pids[m.group(1)] = int(m.group(2))

    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    try:
        while proc.poll() is None:
            if on_running is not None and pids:
                on_running(dict(pids))
            try:
                proc.wait(timeout=poll_s)
            except subprocess.TimeoutExpired:
                pass
            if time.monotonic() - t0 > timeout_s + 30:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=5)
    wall = time.monotonic() - t0
    plant_log = log_dir / 'plant.log'
    text = plant_log.read_text(errors='replace') if plant_log.is_file() else ''
    return GraphRun(proc.returncode, wall, log_dir, parse_summary(text), pids,
                    ''.join(err_lines))


def cleanup(run: GraphRun) -> None:
    """Remove the run's log directory."""
    if run.log_dir.is_dir() and str(run.log_dir).startswith(tempfile.gettempdir()):
        shutil.rmtree(run.log_dir, ignore_errors=True)


if __name__ == '__main__':  # pragma: no cover - manual use
    r = run_graph_bench(duration_s=float(os.environ.get('D', '5')))
    print(r.code, r.wall_s, r.summary)
