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
The baseline control law, one sample at a time: u_bl = -K x + F r - k_i * int(y - y_ref) dt.

Sign convention: the integrator holds I = int (y - y_ref) dt with y = alpha and y_ref the output of
the nominal closed loop (A - B0 K, B0 F) driven by the same r. The law subtracts k_i * I, so a
positive k_i lowers the elevator when alpha exceeds y_ref; B's moment entry is positive, so this
reduces y - y_ref. k_i >= 0 is required.

Discretisation: y_ref comes from the exact ZOH of the nominal closed loop; I is integrated with
forward Euler. At step k the output uses I_k and y_ref_k, then I and the reference model advance.
"""
from __future__ import annotations

from dataclasses import dataclass

from cg_baseline.design import BaselineDesign, DEFAULT_K_I, design_baseline
from cg_common.validation import as_finite_array, check_scalar
from cg_plant.plant import zoh
import numpy as np

__all__ = ['BaselineController', 'BaselineOutput']


@dataclass(frozen=True)
class BaselineOutput:
    """One baseline sample: command u_bl (rad), nominal output y_ref (rad), integral (rad s)."""

    u_bl: float
    y_ref: float
    integral: float


class BaselineController:
    """
    Stateful baseline controller; ``step`` is the function both the simulator and the node call.

    Parameters
    ----------
    design : BaselineDesign, optional
        Gains; default ``design_baseline()``.
    k_i : float
        Integral gain (>= 0), rad of elevator per (rad s) of alpha error. 0 turns the integral off.

    """

    def __init__(self, design: BaselineDesign | None = None, k_i: float = DEFAULT_K_I) -> None:
        self.design = design if design is not None else design_baseline()
        self.k_i = check_scalar('k_i', k_i, lo=0.0)
        self._disc: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self) -> None:
        """Zero the integrator and the nominal reference state."""
        self.integral = 0.0
        self.x_ref = np.zeros(2)

    def set_k_i(self, k_i: float) -> None:
        """Change the integral gain from the next step on (the integrator state is kept)."""
        self.k_i = check_scalar('k_i', k_i, lo=0.0)

    def _ref_model(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        if dt_s not in self._disc:
            Ad, Bd = zoh(self.design.A_cl, self.design.B_cl, dt_s)
            self._disc[dt_s] = (Ad, Bd[:, 0])
        return self._disc[dt_s]

    def step(self, measurement, r: float, dt_s: float) -> BaselineOutput:
        """
        Compute u_bl for the sensed state ``measurement`` = [alpha, q] and reference ``r`` (rad).

        Then advance the integrator and the nominal reference by ``dt_s`` seconds.
        """
        x = as_finite_array('measurement', measurement, (2,))
        r = check_scalar('r', r)
        dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        d = self.design
        # elementwise, as the batched study kernel does (the same bits; see cg_mrac.elementwise)
        x0, x1 = float(x[0]), float(x[1])
        r0, r1 = float(self.x_ref[0]), float(self.x_ref[1])
        y_ref = float(d.C[0, 0] * r0 + d.C[0, 1] * r1)
        u = float(-(d.K[0, 0] * x0 + d.K[0, 1] * x1) + d.F * r - self.k_i * self.integral)
        out = BaselineOutput(u_bl=u, y_ref=y_ref, integral=self.integral)
        Ad, Bd = self._ref_model(dt_s)
        self.integral += dt_s * (x0 - y_ref)
        self.x_ref = np.array([Ad[0, 0] * r0 + Ad[0, 1] * r1 + Bd[0] * r,
                               Ad[1, 0] * r0 + Ad[1, 1] * r1 + Bd[1] * r])
        return out
