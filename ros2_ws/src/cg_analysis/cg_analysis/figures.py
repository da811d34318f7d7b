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
The paper's figures and a run comparison as PNG files (matplotlib, Agg backend, no display).

- ``figure2``: alpha step response of the baseline alone for several c.g. positions.
- ``figure3``: four panels of an adaptive run against a baseline-only run: alpha (with r and the
  nominal response), the adaptive gains, u_bl / u_ad / u, and |e| with the dead-zone level.
- ``comparison``: two runs side by side (alpha vs r, controls, gains, |e|).
The dead-zone level is the run's ``dead_zone`` at each sample, the one the law applied (epsilon,
or epsilon_n m for a normalised law, which moves with m); none is drawn where it is unknown (NaN).
Each returns the path written. Angles are plotted in degrees, time in s. MRAC fallback intervals
(``fallbacks``: (t_start, t_end) in s, the samples the plant applied without u_ad) are shaded.

Every file is written atomically (``write_atomic``: a temporary file in the same directory, then
``os.replace``), so a failed write (disk full) leaves either the complete file or none.
"""
from __future__ import annotations

import os
from pathlib import Path
import tempfile
from typing import Callable, IO, Mapping, Sequence

from cg_sim.simulator import SimResult
import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402, I100
import numpy as np  # noqa: E402, I100

__all__ = ['comparison', 'figure2', 'figure3', 'write_atomic']

_DEG = 180.0 / np.pi
_DPI = 120
_FALLBACK_COLOUR = 'tab:orange'
#: The shade of an interval with the augmentation disengaged (the MRAC inactive).
_DISENGAGED_COLOUR = '0.45'


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], object] | bytes | str) -> Path:
    """
    Write ``path`` completely or not at all: temporary file in its directory, fsync, os.replace.

    ``write`` is the content (bytes, or str written as UTF-8) or a function that writes into the
    binary file object it is given. The file gets the usual permissions (0666 minus the umask).
    On any error (OSError such as ENOSPC) the temporary file is removed and the error raised;
    an existing ``path`` is then left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.', suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as handle:
            if callable(write):
                write(handle)
            else:
                handle.write(write.encode('utf-8') if isinstance(write, str) else write)
            handle.flush()
            os.fsync(handle.fileno())
            umask = os.umask(0)
            os.umask(umask)
            os.fchmod(handle.fileno(), 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        return write_atomic(path, lambda handle: fig.savefig(handle, format='png', dpi=_DPI))
    finally:
        plt.close(fig)


def _shade_fallbacks(axes, fallbacks: Sequence[tuple[float, float]], dt_s: float,
                     disengaged: Sequence[tuple[float, float]] = ()) -> None:
    """
    Shade each MRAC fallback and disengaged interval [t_start, t_end + dt] on every axis.

    Fallbacks (the plant without u_ad) in orange, disengaged intervals (the MRAC inactive) in
    grey; each legend entry once.
    """
    for ax in axes:
        for i, (a, b) in enumerate(fallbacks):
            ax.axvspan(a, b + dt_s, color=_FALLBACK_COLOUR, alpha=0.18, lw=0,
                       label='MRAC fallback (mrac_ok = 0)' if i == 0 else None)
        for i, (a, b) in enumerate(disengaged):
            ax.axvspan(a, b + dt_s, color=_DISENGAGED_COLOUR, alpha=0.18, lw=0,
                       label='augmentation disengaged (engaged = 0)' if i == 0 else None)


def _plot_dead_zone(ax, res: SimResult) -> None:
    """Draw ``res.dead_zone`` over t (dashed; its value in the label when it is constant)."""
    dz = np.asarray(res.dead_zone, dtype=float)
    known = dz[np.isfinite(dz)]
    if not known.size or not np.any(known):
        return
    text = f'dead zone = {known[0]:g}' if np.all(known == known[0]) else 'dead zone (per sample)'
    ax.plot(res.t, dz, color='k', ls='--', lw=0.9, label=text)


def _dt(res: SimResult) -> float:
    return float(np.median(np.diff(res.t))) if len(res.t) > 1 else 0.0


def figure2(runs: Mapping[str, SimResult], path: str | Path) -> Path:
    """alpha(t) of baseline-only step responses, one curve per c.g. position (label -> run)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
    first = next(iter(runs.values()))
    ax.plot(first.t, first.r * _DEG, 'k--', lw=1.0, label='command r')
    for label, res in runs.items():
        ax.plot(res.t, res.alpha * _DEG, lw=1.4, label=label)
    ax.set(xlabel='t (s)', ylabel='alpha (deg)',
           title='Figure 2: alpha step response, baseline only, c.g. positions')
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def cg_text(res: SimResult) -> str:
    """
    Return the run's c.g. position for a title: ``aft c.g. (s = 1)``, ``c.g. s = 0 -> 1``, ...

    From the c.g. position s the run recorded (0 forward, 1 aft); a run whose s moved is named by
    its first and last value.
    """
    s = np.asarray(res.s, dtype=float)
    s = s[np.isfinite(s)]
    if not s.size:
        return 'c.g. not recorded'
    first, last = float(s[0]), float(s[-1])
    if np.ptp(s) > 1e-9:
        return f'c.g. s = {first:g} -> {last:g}'
    names = {0.0: 'forward', 0.5: 'middle', 1.0: 'aft'}
    name = names.get(round(first, 9))
    return f'{name} c.g. (s = {first:g})' if name else f'c.g. s = {first:g}'


def figure3_title(adaptive: SimResult) -> str:
    """Return the title of Figure 3 for the adaptive run ``adaptive`` (its c.g. named)."""
    return f'Figure 3: {cg_text(adaptive)}, adaptive vs baseline only'


def comparison_titles(a: SimResult, b: SimResult,
                      labels: tuple[str, str]) -> tuple[str, str]:
    """Return the column titles of ``comparison``: each run's label and c.g."""
    return tuple(f'{label}: {cg_text(res)}' for res, label in zip((a, b), labels))


def figure3(adaptive: SimResult, baseline: SimResult, path: str | Path, *,
            nominal: np.ndarray | None = None,
            labels: tuple[str, str] = ('adaptive', 'baseline only'),
            fallbacks: Sequence[tuple[float, float]] = (),
            disengaged: Sequence[tuple[float, float]] = ()) -> Path:
    """
    Plot the four panels of the paper's Figure 3 for ``adaptive`` vs ``baseline``.

    ``fallbacks``, ``disengaged``: the adaptive run's MRAC fallback and disengaged intervals
    (s), shaded on every panel.
    """
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 10.0), sharex=True, constrained_layout=True)
    a0, a1, a2, a3 = axes
    a0.plot(adaptive.t, adaptive.r * _DEG, 'k--', lw=0.9, label='command r')
    if nominal is not None:
        a0.plot(adaptive.t, nominal * _DEG, color='0.55', lw=1.0, label='nominal (forward c.g.)')
    a0.plot(baseline.t, baseline.alpha * _DEG, color='tab:red', lw=1.0, label=labels[1])
    a0.plot(adaptive.t, adaptive.alpha * _DEG, color='tab:blue', lw=1.2, label=labels[0])
    a0.set(ylabel='alpha (deg)', title=figure3_title(adaptive))
    a1.plot(adaptive.t, adaptive.K_z[:, 0], label='K_alpha')
    a1.plot(adaptive.t, adaptive.K_z[:, 1], label='K_alphadot')
    a1.plot(adaptive.t, adaptive.K_r, label='K_r')
    a1.set(ylabel='adaptive gains (-)')
    a2.plot(adaptive.t, adaptive.u_bl * _DEG, label='u_bl')
    a2.plot(adaptive.t, adaptive.u_ad * _DEG, label='u_ad')
    a2.plot(adaptive.t, adaptive.u * _DEG, 'k', lw=0.8, label='u = u_bl + u_ad')
    a2.set(ylabel='elevator (deg)')
    a3.plot(adaptive.t, adaptive.e_norm, color='tab:purple', label='|e|')
    _plot_dead_zone(a3, adaptive)
    a3.set(ylabel='|e| (rad, rad/s)', xlabel='t (s)')
    _shade_fallbacks(axes, fallbacks, _dt(adaptive), disengaged)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc='upper right', fontsize=8)
    return _save(fig, path)


def comparison(a: SimResult, b: SimResult, path: str | Path,
               labels: tuple[str, str] = ('run A', 'run B'),
               fallbacks: tuple[Sequence[tuple[float, float]], Sequence[tuple[float, float]]]
               = ((), ()),
               disengaged: tuple[Sequence[tuple[float, float]], Sequence[tuple[float, float]]]
               = ((), ())) -> Path:
    """
    Two runs side by side: alpha vs r, controls, gains and |e| (shared y per row).

    ``fallbacks``, ``disengaged``: each run's MRAC fallback and disengaged intervals (s),
    shaded in its column.
    """
    fig, axes = plt.subplots(4, 2, figsize=(12.0, 9.0), sharex='col', sharey='row',
                             constrained_layout=True)
    titles = comparison_titles(a, b, labels)
    for col, (res, label) in enumerate(zip((a, b), titles)):
        ax = axes[:, col]
        _shade_fallbacks(ax, fallbacks[col], _dt(res), disengaged[col])
        ax[0].plot(res.t, res.r * _DEG, 'k--', lw=0.9, label='r')
        ax[0].plot(res.t, res.alpha * _DEG, lw=1.2, label='alpha')
        ax[0].set_title(label)
        ax[1].plot(res.t, res.u_bl * _DEG, label='u_bl')
        ax[1].plot(res.t, res.u_ad * _DEG, label='u_ad')
        ax[1].plot(res.t, res.u * _DEG, 'k', lw=0.8, label='u')
        ax[2].plot(res.t, res.K_z[:, 0], label='K_alpha')
        ax[2].plot(res.t, res.K_z[:, 1], label='K_alphadot')
        ax[2].plot(res.t, res.K_r, label='K_r')
        ax[3].plot(res.t, res.e_norm, color='tab:purple', label='|e|')
        _plot_dead_zone(ax[3], res)
        ax[3].set_xlabel('t (s)')
        for axis in ax:
            axis.grid(True, alpha=0.3)
            axis.legend(loc='upper right', fontsize=7)
    for row, text in enumerate(('alpha (deg)', 'elevator (deg)', 'gains (-)', '|e|')):
        axes[row, 0].set_ylabel(text)
    return _save(fig, path)
