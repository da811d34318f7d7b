"""The main job end to end: three graph runs recorded, analysed, written to a run folder."""
from __future__ import annotations

import json

from cg_bringup.demo import main as demo_main, simulated_error_reduction
from cg_mrac.laws import RECOMMENDED_LAW
import pytest

pytestmark = pytest.mark.graph

PNG = b'\x89PNG\r\n\x1a\n'


def test_demo_writes_the_run_folder(tmp_path, capsys):
    code = demo_main(['--duration-s', '4', '--dt-s', '0.01', '--out', str(tmp_path / 'runs'),
                      '--json', str(tmp_path / 'metrics.json')])
    out = capsys.readouterr().out
    assert code == 0, out
    (run_dir,) = (tmp_path / 'runs').iterdir()
    assert f'results in {run_dir}/' in out
    for name in ('figure2.png', 'figure3.png', 'comparison.png'):
        data = (run_dir / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 20_000, name
    for bag in ('adaptive', 'recommended', 'baseline'):
        assert (run_dir / 'bags' / bag / 'metadata.yaml').is_file()
    summary = json.loads((run_dir / 'summary.json').read_text())
    # the lock-step graph is deterministic: the bags hold what the simulator computes
    deviation = summary['max_abs_bag_minus_simulation']
    assert set(deviation) == {'adaptive', 'recommended', 'baseline'}
    assert all(v <= 1e-9 for v in deviation.values()), deviation
    assert summary['recommended_law'] == RECOMMENDED_LAW
    metrics = json.loads((tmp_path / 'metrics.json').read_text())
    names = [r['name'] for r in metrics['runs']]
    assert names == ['paper law (graph)', f'{RECOMMENDED_LAW} (graph)', 'baseline only (graph)']
    assert [r['mrac_active'] for r in metrics['runs']] == [True, True, False]
    assert (f'| metric | unit | paper law (graph) | {RECOMMENDED_LAW} (graph) | baseline only '
            '(graph) |') in (run_dir / 'metrics.md').read_text()


def test_the_demos_error_reduction_is_the_readmes_7_6x(tmp_path):
    """
    Check the README's 7.6 x against the demo's own figure.

    README: "same through the recorded node graph (dt 10 ms, ...) 7.6 x": the demo's defaults
    (200 s, 10 ms), flown in-process; the graph's bags hold exactly these runs (the test above
    checks bags = simulation in every demo), so this is the figure the demo prints.
    """
    ratio = simulated_error_reduction()
    assert ratio >= 5.0  # the paper's requirement
    assert round(ratio, 1) == 7.6, ratio
