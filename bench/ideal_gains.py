"""
What fixed augmentation gains can do at aft c.g.: the numbers behind docs/adaptive-laws.md.

Flies the aft aircraft with the baseline and a frozen u_ad (no adaptation), square wave
+/-0.05 rad, period 20 s, 200 s at dt 1 ms, and prints the error reduction (baseline-only RMS of
alpha minus the nominal response over the last period, divided by the augmented one) for:

- the composite law's structure u_ad = theta_alpha alpha + theta_q q + theta_u u_bl with
  - the gains that match the moment row alone (u_ad* of the matched model),
  - the gains ``cg_mrac.design.Placement`` puts the loop's poles with (the composite law's
    target, from the exact aft moment row),
  - the gains that minimise the last period's RMS (Nelder-Mead, from the placed ones);
- the paper's structure u_ad = -K_z z + K_r r with the gains that minimise the same RMS.

    ./run.sh exec python bench/ideal_gains.py        # a few minutes (the searches)
"""
from __future__ import annotations

import sys

from cg_baseline.design import DEFAULT_K_I, design_baseline
from cg_mrac.design import delta_model, design_mrac, placement
from cg_plant.admire import A_AFT, A_FWD, B_AFT, B_FWD, pitch_model
from cg_plant.plant import zoh
import numpy as np
import scipy.optimize

DT, T, AMP, PERIOD = 0.001, 200.0, 0.05, 20.0


def fly(s: float, gains: np.ndarray, structure: str) -> np.ndarray:
    """Fly alpha (n, B) of B frozen-gain loops at c.g. s (rows of ``gains``)."""
    bl = design_baseline()
    K0, K1, F = float(bl.K[0, 0]), float(bl.K[0, 1]), float(bl.F)
    Ad, Bd = zoh(*pitch_model(s), DT)
    Ar, Br = zoh(bl.A_cl, bl.B_cl, DT)
    T10, T11 = design_mrac().T[1]
    n = int(round(T / DT))
    g = np.atleast_2d(gains).T
    x0 = x1 = integ = r0 = r1 = np.zeros(g.shape[1])
    out = np.zeros((n, g.shape[1]))
    for k in range(n):
        r = AMP if (k * DT) % PERIOD < PERIOD / 2 else -AMP
        u_bl = -(K0 * x0 + K1 * x1) + F * r - DEFAULT_K_I * integ
        if structure == 'x_ubl':
            u_ad = g[0] * x0 + g[1] * x1 + g[2] * u_bl
        else:
            u_ad = -(g[0] * x0 + g[1] * (T10 * x0 + T11 * x1)) + g[2] * r
        out[k] = x0
        integ = integ + DT * (x0 - r0)
        r0, r1 = Ar[0, 0] * r0 + Ar[0, 1] * r1 + Br[0, 0] * r, Ar[1, 0] * r0 + Ar[1, 1] * r1 + \
            Br[1, 0] * r
        u = u_bl + u_ad
        x0, x1 = Ad[0, 0] * x0 + Ad[0, 1] * x1 + Bd[0, 0] * u, Ad[1, 0] * x0 + Ad[1, 1] * x1 + \
            Bd[1, 0] * u
    return out


def main() -> int:
    """Print the table."""
    last = slice(int((T - PERIOD) / DT), int(T / DT))
    nominal = fly(0.0, np.zeros(3), 'x_ubl')[last, 0]
    rms_bl = np.sqrt(np.mean((fly(1.0, np.zeros(3), 'x_ubl')[last, 0] - nominal) ** 2))

    def reduction(gains, structure):
        a = fly(1.0, gains, structure)[last]
        return rms_bl / np.sqrt(np.mean((a - nominal[:, None]) ** 2, axis=0))

    b2 = B_AFT[1, 0]
    matched = np.array([-(A_AFT[1, 0] - A_FWD[1, 0]) / b2, -(A_AFT[1, 1] - A_FWD[1, 1]) / b2,
                        -(b2 - B_FWD[1, 0]) / b2])
    a, b = delta_model(DT, 1.0)
    placed = np.array(placement(DT).gains(a[1, 0], a[1, 1], b[1]))
    rows = [('u_ad = th . [alpha, q, u_bl], moment row matched', matched),
            ("u_ad = th . [alpha, q, u_bl], poles placed (the composite law's target)", placed)]
    best = scipy.optimize.minimize(lambda g: 1.0 / reduction(g, 'x_ubl')[0], placed,
                                   method='Nelder-Mead', options={'xatol': 1e-5, 'fatol': 1e-6})
    rows.append(('u_ad = th . [alpha, q, u_bl], least RMS (Nelder-Mead)', best.x))
    paper = scipy.optimize.minimize(lambda g: 1.0 / reduction(g, 'z_r')[0],
                                    np.array([0.457, 0.029, 0.119]), method='Nelder-Mead',
                                    options={'xatol': 1e-5, 'fatol': 1e-6})
    print(f'baseline only: RMS(alpha - nominal), last period {rms_bl:.3e} rad '
          f'({100 * rms_bl / AMP:.1f} % of the amplitude)')
    print('| structure, gains | gains | error reduction |')
    print('|---|---|---:|')
    for label, g in rows:
        print(f'| {label} | {np.round(g, 4).tolist()} | {reduction(g, "x_ubl")[0]:.1f} x |')
    print(f"| u_ad = -K_z z + K_r r (the paper's), least RMS | [K_z, K_r] = "
          f'{np.round(paper.x, 4).tolist()} | {reduction(paper.x, "z_r")[0]:.1f} x |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
