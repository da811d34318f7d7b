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
A small tmpfs for the disk-full tests: the one way they fill a disk.

``tmpfs(path, size)`` creates ``path``, mounts a tmpfs of ``size`` (``mount`` syntax: ``64k``,
``300k``) there and unmounts it (lazily: a process may still hold a file) on leaving. Mounting
needs root (or CAP_SYS_ADMIN); where it is refused, ``unavailable`` is called with the reason
(a test passes ``pytest.skip``), else ``TmpfsUnavailable`` is raised.
"""
from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
import subprocess
from typing import Callable, Iterator, Optional

__all__ = ['tmpfs', 'TmpfsUnavailable']


class TmpfsUnavailable(RuntimeError):
    """A tmpfs cannot be mounted here (not root, no CAP_SYS_ADMIN, no ``mount``)."""


@contextmanager
def tmpfs(path: Path, size: str, *,
          unavailable: Optional[Callable[[str], object]] = None) -> Iterator[Path]:
    """Mount a tmpfs of ``size`` at ``path`` (created) for the ``with`` block; yield ``path``."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    try:
        out = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs', str(path)],
                             capture_output=True, text=True)
        refused = out.returncode != 0
        detail = (out.stderr or out.stdout).strip()
    except OSError as err:  # no mount(8)
        refused, detail = True, str(err)
    if refused:
        reason = f'cannot mount a tmpfs here ({detail}); the disk-full tests need root'
        if unavailable is not None:
            unavailable(reason)
        raise TmpfsUnavailable(reason)
    try:
        yield path
    finally:
        subprocess.run(['umount', '-l', str(path)], capture_output=True)
