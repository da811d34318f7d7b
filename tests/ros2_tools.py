"""
The real ROS 2 Jazzy tools (``ros2`` CLI, launch, launch_testing) for the tests that run them.

They come from ``../shared/ros2-jazzy-tools`` (upstream sources; ``CG_ROS2_TOOLS=DIR`` names
another copy, ``CG_ROS2_TOOLS=none`` opts out): ``./run.sh test`` / ``./run.sh setup`` install
them into ``.venv-ros2-tools`` (a venv of their own: launch_testing's pytest plugin breaks
pytest >= 9, the project's pin) and build the workspace for that venv into
``ros2_ws/install-ros2-tools``. ``tools_env()`` is the environment a user has after
``. .venv-ros2-tools/bin/activate && . .venv-ros2-tools/.ros2-jazzy-tools/setup.bash &&
. ros2_ws/install-ros2-tools/setup.bash`` (what ``./run.sh ros2-shell`` opens), plus the test
session's ROS_DOMAIN_ID, localhost discovery and ROS_HOME (conftest.py). Without the folder
(a user's fresh clone) the tests skip, saying why; with it but not installed they fail.
"""
from __future__ import annotations

import functools
import os
from pathlib import Path
import signal
import subprocess
import time
from typing import Iterable

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS_VENV = ROOT / '.venv-ros2-tools'
TOOLS_INSTALL = ROOT / 'ros2_ws' / 'install-ros2-tools'
#: Variables of the project's environment (./run.sh) that the tools' setup scripts set anew.
#: ros_wheels_bootstrapper (the ros-jazzy wheels' .pth) re-executes Python once with the venv's
#: lib/ on LD_LIBRARY_PATH and marks it done: the tools' Python must do that for its own venv.
_PROJECT_VARS = ('VIRTUAL_ENV', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'PYTHONPATH',
                 'COLCON_PREFIX_PATH', 'LD_LIBRARY_PATH', '_ROS_WHEELS_BOOTSTRAP_COMPLETE')


def tools_source() -> Path | None:
    """Return the ros2-jazzy-tools folder the tests use, or None (absent, or opted out)."""
    name = os.environ.get('CG_ROS2_TOOLS')
    if name == 'none':
        return None
    src = Path(name) if name else ROOT.parent / 'shared' / 'ros2-jazzy-tools'
    return src if (src / 'install.sh').is_file() else None


def _skip_reason() -> str:
    if os.environ.get('CG_ROS2_TOOLS') == 'none':
        return 'CG_ROS2_TOOLS=none: the tests that run the real ros2 CLI / launch are off'
    return ('the real ros2 CLI / launch / launch_testing are not here: they come from '
            '../shared/ros2-jazzy-tools (or CG_ROS2_TOOLS=DIR), which is not beside this '
            'checkout; CI has it (README, "Tests with the real ROS 2 tools")')


@functools.lru_cache(maxsize=1)
def _environment() -> tuple[tuple[str, str], ...]:
    base = {k: v for k, v in os.environ.items() if k not in _PROJECT_VARS}
    project = (str(ROOT / '.venv'), str(ROOT / 'ros2_ws' / 'install' / ''))
    base['PATH'] = os.pathsep.join(p for p in base.get('PATH', '').split(os.pathsep)
                                   if not p.startswith(project))
    script = (f'set -e; . "{TOOLS_VENV}/bin/activate"; '
              f'. "{TOOLS_VENV}/.ros2-jazzy-tools/setup.bash"; '
              f'. "{TOOLS_INSTALL}/setup.bash"; env -0')
    out = subprocess.run(['bash', '-c', script], env=base, capture_output=True, timeout=120,
                         check=True).stdout
    return tuple(tuple(item.split('=', 1)) for item in out.decode().split('\0') if '=' in item)


def tools_env(**extra: str) -> dict[str, str]:
    """Return the environment with the real tools sourced (else skip / fail, see the module)."""
    src = tools_source()
    if src is None:
        pytest.skip(_skip_reason())
    ready = (TOOLS_VENV / '.cg-ros2-tools.sha256', TOOLS_VENV / '.ros2-jazzy-tools' /
             'setup.bash', TOOLS_INSTALL / 'setup.bash')
    if not all(p.is_file() for p in ready):
        pytest.fail(f'{src} is beside this checkout, but its tools are not installed in '
                    f'{TOOLS_VENV.name}: run ./run.sh setup (./run.sh test does it too)')
    return {**dict(_environment()), **extra}


def ros2(*args: str, timeout: float = 60.0, check: bool = True, cwd: Path | None = None,
         env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``ros2 ARGS`` (as a user types it) and return it; ``check``: exit 0 or fail."""
    result = subprocess.run(['ros2', *args], env=env or tools_env(), cwd=cwd,
                            capture_output=True, text=True, timeout=timeout,
                            stdin=subprocess.DEVNULL)
    if check and result.returncode != 0:
        pytest.fail(f'ros2 {" ".join(args)} exited with {result.returncode}:\n'
                    f'{result.stdout}{result.stderr}')
    return result


def stop_daemon() -> None:
    """``ros2 daemon stop`` (the CLI starts a daemon on first use; nothing may be left)."""
    ros2('daemon', 'stop', timeout=60, check=False)
    status = ros2('daemon', 'status', timeout=60, check=False)
    assert 'not running' in status.stdout, status.stdout + status.stderr


def session_pids(sid: int) -> list[int]:
    """Return the processes of session ``sid`` that still run (zombies excluded)."""
    out = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
        except OSError:
            continue
        fields = stat.rsplit(')', 1)[1].split()  # after "pid (comm)": state ppid pgrp session
        if int(fields[3]) == sid and fields[0] != 'Z':
            out.append(int(entry.name))
    return out


class Terminal:
    """
    One command run as in a terminal of its own.

    Its own session (Ctrl-C goes to its process group), output in ``log``; closing it sends
    Ctrl-C, then kills what is left of the group.
    """

    def __init__(self, log: Path, argv: Iterable[str], env: dict[str, str] | None = None,
                 cwd: Path | None = None) -> None:
        self.log = Path(log)
        self.argv = list(argv)
        self._out = open(self.log, 'w', encoding='utf-8')
        self.proc = subprocess.Popen(self.argv, stdout=self._out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env or tools_env(),
                                     cwd=cwd, start_new_session=True)

    def text(self) -> str:
        return self.log.read_text(encoding='utf-8', errors='replace')

    def wait_for(self, text: str, timeout_s: float) -> None:
        """Wait until ``text`` is in the output (fails if the command ends first)."""
        deadline = time.monotonic() + timeout_s
        while text not in self.text():
            if self.proc.poll() is not None and text not in self.text():
                pytest.fail(f'{" ".join(self.argv)} ended ({self.proc.returncode}) before '
                            f'printing {text!r}:\n{self.text()[-4000:]}')
            if time.monotonic() > deadline:
                pytest.fail(f'no {text!r} within {timeout_s:.0f} s from '
                            f'{" ".join(self.argv)}:\n{self.text()[-4000:]}')
            time.sleep(0.1)

    def ctrl_c(self) -> None:
        """Do what Ctrl-C in the terminal does: SIGINT to the whole foreground process group."""
        os.killpg(self.proc.pid, signal.SIGINT)

    def wait(self, timeout_s: float) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{" ".join(self.argv)} still runs after {timeout_s:.0f} s:\n'
                        f'{self.text()[-4000:]}')

    def left_over(self) -> list[int]:
        """Return the processes of this terminal's session left running after the command."""
        return session_pids(self.proc.pid)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.ctrl_c()
                self.proc.wait(timeout=30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        for pid in self.left_over():
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._out.close()

    def __enter__(self) -> 'Terminal':
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def launch_pids(text: str) -> dict[str, list[int]]:
    """Node executable -> pids, from launch's ``[INFO] [NAME-N]: process started with pid [P]``."""
    import re

    out: dict[str, list[int]] = {}
    for name, pid in re.findall(r'\[INFO\] \[([\w]+)-\d+\]: process started with pid \[(\d+)\]',
                                text):
        out.setdefault(name, []).append(int(pid))
    return out
