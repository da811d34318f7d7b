"""
The compose graph's own command lines, run here as plain processes (no container engine).

Every node service of docker/compose.yaml is started with exactly its ``command`` (compose
variables substituted, ``ros2 run PKG EXE`` resolved to the installed executable, the image's
/cg_mrac and /bags paths mapped to this checkout and a temporary folder). The plant must finish
its run, and the recorder must leave a bag that an independent reader (rosbags) opens with one
/plant/state and one /plant/applied message per step.
"""
from __future__ import annotations

import os
from pathlib import Path
import re
import shlex
import signal
import subprocess

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
NODE_ORDER = ('recorder', 'reference', 'baseline', 'mrac', 'plant')
DURATION_S = 0.3
DT_S = 0.001

pytestmark = pytest.mark.graph


def substitute(text: str, env: dict[str, str]) -> str:
    """Apply compose's ${VAR:-default} / ${VAR} interpolation."""
    def value(match: re.Match) -> str:
        name, default = match.group(1), match.group(3)
        return env.get(name) or (default if default is not None else '')
    return re.sub(r'\$\{(\w+)(:-([^}]*))?\}', value, text)


def local_argv(command: str, env: dict[str, str], bags: Path) -> list[str]:
    """Return the service command as it runs on this machine's pip-path workspace."""
    argv = shlex.split(substitute(command, env))
    assert argv[:2] == ['ros2', 'run'], argv
    package, executable = argv[2], argv[3]
    exe = ROOT / 'ros2_ws' / 'install' / package / 'lib' / package / executable
    rest = [a.replace('/cg_mrac/', f'{ROOT}/').replace('/bags/', f'{bags}/') for a in argv[4:]]
    return [str(exe), *rest]


def test_compose_commands_run_a_recorded_closed_loop(tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader

    services = yaml.safe_load((ROOT / 'docker' / 'compose.yaml').read_text())['services']
    env = {'CG_DURATION_S': repr(DURATION_S), 'CG_BAG': 'compose_run'}
    procs: dict[str, subprocess.Popen] = {}
    logs = {}
    try:
        for name in NODE_ORDER:
            logs[name] = open(tmp_path / f'{name}.log', 'w+')
            procs[name] = subprocess.Popen(
                local_argv(services[name]['command'], env, tmp_path), stdout=logs[name],
                stderr=subprocess.STDOUT, start_new_session=True, env=dict(os.environ))
        plant_code = procs['plant'].wait(timeout=120)
    finally:
        for name, proc in procs.items():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
        codes = {}
        for name, proc in procs.items():
            try:
                codes[name] = proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                codes[name] = proc.wait()
        text = {}
        for name, log in logs.items():
            log.seek(0)
            text[name] = log.read()
            log.close()
    assert plant_code == 0, text['plant'][-2000:]
    assert codes['recorder'] == 0, text['recorder'][-2000:]
    bag = tmp_path / 'compose_run'
    assert (bag / 'metadata.yaml').is_file(), sorted(p.name for p in tmp_path.iterdir())
    steps = round(DURATION_S / DT_S)
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get('/plant/state') == steps, counts
    assert counts.get('/plant/applied') == steps, counts
