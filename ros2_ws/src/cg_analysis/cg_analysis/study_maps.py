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
PNG maps of a study: error reduction and run class over two of its dimensions.

(gamma, amplitude), (gamma, epsilon) and, for one tuning, (amplitude, noise level): where >= 5x
stops (the frontier).

Each cell's colour is log10 of the error reduction (baseline-only period RMS / adaptive, at the
end of the run), its text the reduction and the run class letter (U unstable, P pinned,
D drifting, C converged). The (gamma, epsilon) map shows, per tuning, the worst case over all
amplitudes (the scale-invariance question: does ONE tuning serve every amplitude?); the
(gamma, amplitude) map is drawn at the epsilon whose worst case is best. The (amplitude, noise)
map shows the worst case over the noise seeds and outlines the cells with >= 5x and converged.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

from cg_analysis.study_metrics import STATUSES
import numpy as np

__all__ = ['best_epsilon', 'cell_grid', 'write_maps']

_LETTER = {'unstable': 'U', 'pinned': 'P', 'drifting': 'D', 'converged': 'C'}


def _worst(rows: Sequence[dict[str, Any]]) -> tuple[float, str]:
    """Smallest reduction and worst class of a set of rows (unstable counts as reduction 0)."""
    status = min((r['status'] for r in rows), key=STATUSES.index)
    reds = [0.0 if r['status'] == 'unstable' or not math.isfinite(r['reduction_end'])
            else r['reduction_end'] for r in rows]
    return min(reds), status


def cell_grid(rows: Sequence[dict[str, Any]], x: str, y: str):
    """(x values, y values, reduction (ny, nx), class (ny, nx)): worst case per (x, y) cell."""
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    red = np.full((len(ys), len(xs)), np.nan)
    cls = np.full((len(ys), len(xs)), '', dtype=object)
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            cell = [r for r in rows if r[x] == xv and r[y] == yv]
            if cell:
                red[j, i], cls[j, i] = _worst(cell)
    return xs, ys, red, cls


def best_epsilon(rows: Sequence[dict[str, Any]]) -> float:
    """Return the epsilon whose best gamma has the largest worst-case reduction over amplitudes."""
    score: dict[float, float] = {}
    for eps in {r['epsilon'] for r in rows}:
        for g in {r['gamma'] for r in rows if r['epsilon'] == eps}:
            cell = [r for r in rows if r['epsilon'] == eps and r['gamma'] == g]
            red, status = _worst(cell)
            val = red if status == 'converged' else 0.1 * red
            score[eps] = max(score.get(eps, -1.0), val)
    return max(score, key=lambda e: (score[e], -e))


def _draw(path: Path, xs, ys, red, cls, xlabel: str, ylabel: str, title: str,
          frontier: float | None = None) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(max(5.0, 2.2 + 0.8 * len(xs)),
                                    max(3.0, 1.4 + 0.5 * len(ys))))
    with np.errstate(divide='ignore', invalid='ignore'):
        val = np.log10(np.where(red > 0, red, 1e-3))
    im = ax.imshow(val, origin='lower', cmap='RdYlGn', vmin=-0.3, vmax=2.0, aspect='auto')
    for j in range(len(ys)):
        for i in range(len(xs)):
            if cls[j, i]:
                text = f'{red[j, i]:.1f}\n{_LETTER[cls[j, i]]}'
                ax.text(i, j, text, ha='center', va='center', fontsize=7,
                        color='k' if cls[j, i] != 'unstable' else 'w')
            if cls[j, i] == 'unstable':
                ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, color='k'))
            elif frontier is not None and cls[j, i] == 'converged' and red[j, i] >= frontier:
                ax.add_patch(plt.Rectangle((i - 0.45, j - 0.45), 0.9, 0.9, fill=False,
                                           edgecolor='k', linewidth=1.5))
    ax.set_xticks(range(len(xs)), [f'{v:g}' for v in xs], rotation=45)
    ax.set_yticks(range(len(ys)), [f'{v:g}' for v in ys])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    cb = fig.colorbar(im, ax=ax)
    cb.set_label('log10 error reduction (baseline / adaptive)')
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_maps(rows: Sequence[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Write the maps of every (law, c.g., noise) slice that has a 2-D grid; return the paths."""
    out_dir = Path(out_dir)
    paths = []
    slices: dict[tuple, list] = {}
    for r in rows:
        slices.setdefault((r['law'], r['cg'], r['noise'], r['duration_s']), []).append(r)
    for (law, cg, noise, dur), sub in sorted(slices.items()):
        tag = f'{law}_{cg}_noise{noise:g}_{dur:g}s'
        desc = f'law {law}, c.g. {cg}, noise x{noise:g}, {dur:g} s'
        if len({r['gamma'] for r in sub}) > 1 and len({r['epsilon'] for r in sub}) > 1:
            xs, ys, red, cls = cell_grid(sub, 'gamma', 'epsilon')
            p = out_dir / f'map_gamma_epsilon_{tag}.png'
            amps = sorted({r['amplitude_rad'] for r in sub})
            _draw(p, xs, ys, red, cls, 'gamma', 'epsilon',
                  f'{desc}\nworst case over amplitudes {amps}')
            paths.append(p)
        if len({r['gamma'] for r in sub}) > 1 and len({r['amplitude_rad'] for r in sub}) > 1:
            eps = best_epsilon(sub)
            at = [r for r in sub if r['epsilon'] == eps]
            xs, ys, red, cls = cell_grid(at, 'gamma', 'amplitude_rad')
            p = out_dir / f'map_gamma_amplitude_{tag}.png'
            _draw(p, xs, ys, red, cls, 'gamma', 'amplitude (rad)',
                  f'{desc}, epsilon {eps:g}')
            paths.append(p)
    by_tuning: dict[tuple, list] = {}
    for r in rows:
        by_tuning.setdefault((r['law'], r['gamma'], r['epsilon'], r['extra'], r['cg'],
                              r['duration_s']), []).append(r)
    for (law, g, eps, _, cg, dur), sub in sorted(by_tuning.items()):
        if len({r['noise'] for r in sub}) > 1 and len({r['amplitude_rad'] for r in sub}) > 1:
            xs, ys, red, cls = cell_grid(sub, 'amplitude_rad', 'noise')
            p = out_dir / f'map_amplitude_noise_{law}_g{g:g}_e{eps:g}_{cg}_{dur:g}s.png'
            seeds = max(len({r['seed'] for r in sub if r['noise'] == n})
                        for n in {r['noise'] for r in sub})
            _draw(p, xs, ys, red, cls, 'amplitude (rad)', 'noise level (x 0.0005 rad, '
                  '0.002 rad/s)', f'law {law}, gamma {g:g}, epsilon {eps:g}, c.g. {cg}, '
                  f'{dur:g} s\nworst of {seeds} seeds; outlined: converged and >= 5x',
                  frontier=5.0)
            paths.append(p)
    return paths
