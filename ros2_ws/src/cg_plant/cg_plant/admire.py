"""ADMIRE pitch-axis matrices at the forward and aft c.g. (the paper, eqs. (2)-(3)).

State x = [alpha, q] (rad, rad/s), input u = elevator deflection (rad), output y = alpha.
The c.g. position s is normalised: s = 0 is the most forward c.g., s = 1 the most aft; in
between A and B are interpolated linearly (the paper gives only the two end points).
"""
from __future__ import annotations

import numpy as np

from cg_plant.validation import check_scalar

__all__ = ['A_AFT', 'A_FWD', 'B_AFT', 'B_FWD', 'C_ALPHA', 'pitch_model']

A_FWD = np.array([[-1.453, 0.9672],
                  [5.181, -1.639]])
B_FWD = np.array([[0.4467],
                  [34.79]])
A_AFT = np.array([[-1.45, 0.9673],
                  [15.08, -1.414]])
B_AFT = np.array([[0.4461],
                  [31.77]])
#: Output matrix: the controlled output is the angle of attack.
C_ALPHA = np.array([[1.0, 0.0]])

for _m in (A_FWD, B_FWD, A_AFT, B_AFT, C_ALPHA):
    _m.setflags(write=False)


def pitch_model(s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return (A, B) of shapes (2, 2) and (2, 1) at normalised c.g. position ``s`` in [0, 1]."""
    s = check_scalar('c.g. position s', s, lo=0.0, hi=1.0)
    return A_FWD + s * (A_AFT - A_FWD), B_FWD + s * (B_AFT - B_FWD)
