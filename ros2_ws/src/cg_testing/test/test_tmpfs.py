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

"""``cg_testing.tmpfs``: mounted for the block and unmounted after, or refused with a reason."""
from __future__ import annotations

import errno
import os
from pathlib import Path
import subprocess

from cg_testing import tmpfs as tmpfs_module
from cg_testing.tmpfs import tmpfs, TmpfsUnavailable
import pytest


def _refusing_mount(monkeypatch) -> list[list[str]]:
    calls: list[list[str]] = []

    def run(cmd, **_kwargs):
        calls.append(list(cmd))
        return subprocess.CompletedProcess(cmd, 32, '', 'mount: only root can do that')

    monkeypatch.setattr(tmpfs_module.subprocess, 'run', run)
    return calls


def test_a_refused_mount_raises_with_the_reason(tmp_path, monkeypatch) -> None:
    calls = _refusing_mount(monkeypatch)
    with pytest.raises(TmpfsUnavailable, match='only root can do that'):
        with tmpfs(tmp_path / 'disk', '64k'):
            pytest.fail('the block ran without a tmpfs')
    assert calls == [['mount', '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs',
                      str(tmp_path / 'disk')]]  # no umount of what was never mounted


def test_a_refused_mount_calls_unavailable_first(tmp_path, monkeypatch) -> None:
    _refusing_mount(monkeypatch)
    reasons: list[str] = []
    with pytest.raises(TmpfsUnavailable):
        with tmpfs(tmp_path / 'disk', '64k', unavailable=reasons.append):
            pass
    assert len(reasons) == 1 and 'cannot mount a tmpfs here' in reasons[0]
    with pytest.raises(pytest.skip.Exception, match='need root'):
        with tmpfs(tmp_path / 'disk', '64k', unavailable=pytest.skip):
            pass


def test_no_mount_command_is_a_refusal(tmp_path, monkeypatch) -> None:
    def run(cmd, **_kwargs):
        raise FileNotFoundError(errno.ENOENT, 'No such file or directory', cmd[0])

    monkeypatch.setattr(tmpfs_module.subprocess, 'run', run)
    with pytest.raises(TmpfsUnavailable, match='No such file'):
        with tmpfs(tmp_path / 'disk', '64k'):
            pass


def test_the_mount_is_undone_when_the_block_fails(tmp_path, monkeypatch) -> None:
    calls: list[list[str]] = []
    monkeypatch.setattr(tmpfs_module.subprocess, 'run',
                        lambda cmd, **_kw: calls.append(list(cmd))
                        or subprocess.CompletedProcess(cmd, 0, '', ''))
    with pytest.raises(RuntimeError, match='the test failed'):
        with tmpfs(tmp_path / 'disk', '300k') as disk:
            assert disk == tmp_path / 'disk' and disk.is_dir()
            raise RuntimeError('the test failed')
    assert calls[-1] == ['umount', '-l', str(tmp_path / 'disk')]


def test_a_real_tmpfs_fills_at_its_size(tmp_path) -> None:
    with tmpfs(tmp_path / 'disk', '64k', unavailable=pytest.skip) as disk:
        assert os.path.ismount(disk)
        with pytest.raises(OSError) as err:
            Path(disk / 'filler').write_bytes(b'\0' * 256 * 1024)
        assert err.value.errno == errno.ENOSPC
    assert not os.path.ismount(tmp_path / 'disk')
