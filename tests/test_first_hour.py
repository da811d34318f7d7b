"""
First-hour mistakes and small surprises (issue 21 item 6), as users meet them.

- a recorder started by hand before the supervisor: the supervisor starts the graph and the
  plant waits for the recorder (README "Your own reference"); with ``--record`` as well it refuses
  in one line (two nodes /recorder);
- ``--domain auto`` takes its range from ``--domain-range`` or ``CG_MRAC_DOMAINS``, and a range
  with no free ID ends in one line with exit code 8;
- ``analyse`` of one bag says which figures it wrote and why the others are missing, and the
  figures' titles name the run's c.g.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time

from cg_bringup.graph import find_executable
from cg_common.exit_codes import EXIT_BAD_PARAMETERS, EXIT_NO_FREE_DOMAIN
from cg_sim.scenario import SCENARIOS
from cg_sim.simulator import simulate
from graph_helpers import bag_columns, Supervised
import numpy as np
import pytest
from synthetic_bags import write_run_bag

DT = 0.01
ARGS = ('--scenario', 'fig3_aft', '--set', f'plant.dt_s={DT}')


@pytest.mark.graph
@pytest.mark.timeout(400)
def test_a_recorder_started_by_hand_is_waited_for_under_the_supervisor_too(tmp_path):
    from cg_testing.recording import start_recorder, stop

    scenario = SCENARIOS['fig3_aft'].replace(duration_s=5.0, plant={'dt_s': DT})
    bag = tmp_path / 'bag'
    rec = start_recorder(bag)
    try:
        time.sleep(3.0)  # started by hand, a little before the graph
        assert rec.poll() is None
        with Supervised(tmp_path / 'twice', *ARGS, '--duration-s', '5', '--record',
                        str(tmp_path / 'second_bag')) as twice:
            twice_code = twice.wait(120)
            twice_text = twice.text()
        with Supervised(tmp_path / 'log', *ARGS, '--duration-s', '5') as sup:
            code = sup.wait(300)
            text, plant = sup.text(), sup.node_log('plant')
        stop(rec, signal.SIGINT)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert twice_code == EXIT_BAD_PARAMETERS, twice_text
    refusal = [ln for ln in twice_text.splitlines() if 'a recorder is on ROS_DOMAIN_ID' in ln]
    assert len(refusal) == 1 and '] started ' not in twice_text, twice_text
    assert code == 0, text
    assert 'recorder on the graph: waiting for it' in plant, plant
    t, cols, _ = bag_columns(bag, '/plant/applied')
    np.testing.assert_array_equal(t, np.arange(scenario.n_steps) * scenario.plant.dt_ns)
    assert np.max(np.abs(cols['alpha_true'] - simulate(scenario).alpha)) == 0.0


def _supervisor(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(find_executable('cg_bringup', 'supervisor')), *args],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, **(env or {})))


@pytest.mark.graph
@pytest.mark.timeout(400)
def test_domain_auto_takes_a_range_and_says_in_one_line_when_none_is_free(tmp_path):
    held = int(os.environ['ROS_DOMAIN_ID'])  # this test session holds it (conftest.py)
    for how in (['--domain-range', f'{held}-{held}'], []):
        env = {} if how else {'CG_MRAC_DOMAINS': f'{held}-{held}'}
        out = _supervisor('--domain', 'auto', *how, '--duration-s', '1', env=env)
        assert out.returncode == EXIT_NO_FREE_DOMAIN, (how, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and f'no free ROS_DOMAIN_ID in {held}..{held}' in lines[0], lines
        assert 'Traceback' not in out.stderr
    bad = _supervisor('--domain', 'auto', '--domain-range', '9-3', '--duration-s', '1')
    assert bad.returncode == EXIT_BAD_PARAMETERS and 'LO <= HI' in bad.stderr, bad.stderr
    # A range with free IDs (other runs on this machine may hold some): the run takes one.
    lo, hi = (held, held + 20) if held <= 212 else (held - 20, held)
    ok = _supervisor('--domain', 'auto', '--domain-range', f'{lo}-{hi}', *ARGS,
                     '--duration-s', '2', '--log-dir', str(tmp_path / 'log'))
    assert ok.returncode == 0, ok.stderr
    taken = int(ok.stderr.split('on ROS_DOMAIN_ID=')[1].split(':')[0])
    assert lo <= taken <= hi and taken != held, ok.stderr


def _analyse(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(find_executable('cg_analysis', 'analyse')), *args],
                          capture_output=True, text=True, timeout=300)


def test_analyse_says_which_figures_it_wrote_and_why_not_the_others(tmp_path):
    forward = SCENARIOS['forward_adaptive'].replace(duration_s=6.0, plant={'dt_s': DT})
    bag = write_run_bag(tmp_path / 'fwd', simulate(forward), forward.plant.dt_ns)
    one = _analyse(str(bag), '--no-fig2', '--out', str(tmp_path / 'one'))
    assert one.returncode == 0, one.stderr
    assert f'wrote {tmp_path / "one" / "metrics.md"}' in one.stdout
    assert ('not written: figure3.png: needs a run with the MRAC active and one of baseline '
            'only; given 1 with and 0 without') in one.stdout, one.stdout
    assert 'not written: comparison.png: needs two runs; given 1' in one.stdout
    assert 'not written: figure2.png: --no-fig2' in one.stdout
    assert not (tmp_path / 'one' / 'figure3.png').exists()
    two = _analyse(str(bag), '--sim', 'fig2_forward', '--dt-s', str(DT), '--duration-s', '6',
                   '--no-fig2', '--out', str(tmp_path / 'two'))
    assert two.returncode == 0, two.stderr
    titles = json.loads((tmp_path / 'two' / 'metrics.json').read_text())['figures']['titles']
    assert titles['figure3.png'] == ('Figure 3: forward c.g. (s = 0), adaptive vs baseline '
                                     'only'), titles
    assert 'aft' not in titles['comparison.png'] and 'forward c.g.' in titles['comparison.png']
    assert f'wrote {tmp_path / "two" / "figure3.png"} (Figure 3: forward c.g.' in two.stdout
    for name in ('figure3.png', 'comparison.png'):
        assert (tmp_path / 'two' / name).read_bytes().startswith(b'\x89PNG')


def test_a_node_that_refuses_its_parameters_is_reported_as_such(capsys):
    """
    Check that a node refusing its parameters is reported as such.

    The MRAC's exit 2 (bad parameters) is passed on as the run's, with its own reason: not the
    respawn policy's 'the plant flies on u_bl alone meanwhile', which no longer holds (issue 21
    item 3; the supervisor's own check refuses such values first, so this is the policy alone).
    """
    from cg_bringup.graph import NODES
    from cg_bringup.supervisor import Supervisor
    from cg_bringup.graph import build_params

    sup = Supervisor(build_params(), check_domain=False)
    mrac = next(s for s in NODES if s.name == 'mrac')
    assert sup._on_exit(mrac, EXIT_BAD_PARAMETERS) == EXIT_BAD_PARAMETERS
    line = capsys.readouterr().err.strip()
    assert 'mrac died (exit code 2: its parameters were refused' in line, line
    assert 'stopping the run (exit code 2)' in line and 'flies on u_bl' not in line, line
