"""
Reference: the in-process simulator (``cg_sim.simulator.simulate``), steps per second.

The same step functions the nodes call, in one loop with no messages: the ceiling of any graph
that runs them. Run alone::

    ./run.sh exec python bench/ref_simulator.py --duration-s 20
"""
from __future__ import annotations

import argparse
import json
import time

__all__ = ['measure']


def measure(scenario: str = 'fig3_aft', duration_s: float = 20.0) -> dict:
    """Steps/s of ``simulate`` on ``scenario`` shortened to ``duration_s`` (best of 2 runs)."""
    from cg_sim.scenario import get_scenario
    from cg_sim.simulator import simulate
    sc = get_scenario(scenario).replace(duration_s=duration_s)
    best = float('inf')
    for _ in range(2):
        t0 = time.perf_counter()
        simulate(sc)
        best = min(best, time.perf_counter() - t0)
    return {'scenario': scenario, 'steps': sc.n_steps, 'wall_s': best,
            'rate': sc.n_steps / best, 'dt_s': sc.plant.dt_s}


def main(argv: list[str] | None = None) -> None:
    """Command line."""
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', default='fig3_aft')
    p.add_argument('--duration-s', type=float, default=20.0)
    a = p.parse_args(argv)
    print(json.dumps(measure(a.scenario, a.duration_s)))


if __name__ == '__main__':
    main()
