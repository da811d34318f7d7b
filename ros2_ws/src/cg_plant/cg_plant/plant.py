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
Discrete-time simulation of the pitch plant: exact ZOH, c.g. schedule, noise, elevator limit.

One step of the plant advances x_k -> x_{k+1} with the input held constant over [t_k, t_k + dt]:
x_{k+1} = Ad(s_k) x_k + Bd(s_k) u_k, with (Ad, Bd) = ZOH of (A(s_k), B(s_k)) and s_k = s(t_k).
Time is counted in whole steps so that t_k = k * dt exactly (the node graph stamps t_k in ns).

Optionally (``cg_plant.actuator``, both off by default) the command passes a pure input delay
and a first-order elevator servo with rate and position limit before it reaches the airframe;
the step is then the exact discretisation of that chain (``actuator.chain_step``).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import math

from cg_common.validation import as_finite_array, check_scalar
from cg_plant.actuator import chain_row, chain_step, delay_split
from cg_plant.admire import pitch_model
from cg_plant.schedule import CgSchedule, ConstantCg
import numpy as np
import scipy.linalg

__all__ = ['PitchPlant', 'PlantStep', 'saturate', 'zoh']


def zoh(A: np.ndarray, B: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Exact zero-order-hold discretisation of (A, B) for sample time ``dt_s`` (s).

    Uses the block matrix exponential expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]].
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    if A.shape != (n, n):
        raise ValueError(f'Incompatible dimensions of A matrix; expected {(n, n)} but found '
                         f'{A.shape}')
    dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * dt_s)
    return E[:n, :n], E[:n, n:]


def saturate(u: float, limit: float | None) -> float:
    """Clip ``u`` to [-limit, limit]; ``limit`` None or <= 0 means no limit."""
    if limit is None or limit <= 0.0:
        return float(u)
    return float(min(max(u, -limit), limit))


@dataclass(frozen=True)
class PlantStep:
    """
    What one plant step applied: input after the limit (rad) and the c.g. position used.

    ``elevator`` (rad) is what an elevator position sensor reads at the end of the step: the
    servo's deflection when a servo is modelled, else the command applied (an input delay without
    a servo is then not seen by the controllers: it stays unmodelled). The input-aware laws take
    it as the elevator of the previous sample.
    """

    u_applied: float
    s: float
    elevator: float = 0.0


class PitchPlant:
    """
    The ADMIRE pitch plant with a scheduled c.g., simulated with exact ZOH.

    Parameters
    ----------
    dt_s : float
        Sample time (s), > 0.
    schedule : CgSchedule, optional
        c.g. position s(t); default forward c.g.
    x0 : array_like, shape (2,), optional
        Initial state [alpha (rad), q (rad/s)].
    noise_std : array_like, shape (2,), optional
        Standard deviation of the Gaussian sensor noise on [alpha, q] (rad, rad/s).
    seed : int, optional
        Seed of the noise generator (numpy default_rng).
    u_limit_rad : float, optional
        Elevator position limit (rad); None or 0 for none.
    servo_bandwidth_rad_s : float, optional
        Bandwidth omega (rad/s) of a first-order elevator servo omega / (s + omega) between the
        command and the airframe; None: no servo (the deflection is the command).
    servo_rate_limit_rad_s : float, optional
        Rate limit of the servo (rad/s); None or 0 for none.
    servo_limit_rad : float, optional
        Deflection limit of the servo (rad), applied to its command; None or 0 for none.
    input_delay_s : float, optional
        Pure delay of the command (s), >= 0: whole samples are a FIFO of past commands, a
        fraction of a sample splits the command over two samples (exact, ``cg_plant.actuator``).
    input_delay_on_s : float, optional
        Time (s) from which the delay acts; before it the command goes straight through (the
        FIFO keeps filling, so at the switch the airframe gets the commands of tau ago).

    """

    def __init__(self, dt_s: float, schedule: CgSchedule | None = None, x0=(0.0, 0.0),
                 noise_std=(0.0, 0.0), seed: int = 0, u_limit_rad: float | None = None, *,
                 servo_bandwidth_rad_s: float | None = None,
                 servo_rate_limit_rad_s: float | None = None,
                 servo_limit_rad: float | None = None, input_delay_s: float = 0.0,
                 input_delay_on_s: float = 0.0) -> None:
        self.dt_s = check_scalar('dt_s', dt_s, lo=0.0, lo_open=True)
        self.schedule: CgSchedule = schedule if schedule is not None else ConstantCg(0.0)
        self._x0 = as_finite_array('x0', x0, (2,))
        self.noise_std = as_finite_array('noise_std', noise_std, (2,))
        if np.any(self.noise_std < 0):
            raise ValueError(f'noise_std must be >= 0; found {self.noise_std.tolist()}')
        self._noisy = bool(np.any(self.noise_std > 0))
        self.seed = int(seed)
        self.u_limit_rad = None if u_limit_rad is None else check_scalar(
            'u_limit_rad', u_limit_rad, lo=0.0)
        self.servo_bandwidth_rad_s = None if servo_bandwidth_rad_s is None else check_scalar(
            'servo_bandwidth_rad_s', servo_bandwidth_rad_s, lo=0.0, lo_open=True)
        rate = None if servo_rate_limit_rad_s is None else check_scalar(
            'servo_rate_limit_rad_s', servo_rate_limit_rad_s, lo=0.0)
        self.servo_rate_limit_rad_s = rate or None
        servo_limit = None if servo_limit_rad is None else check_scalar(
            'servo_limit_rad', servo_limit_rad, lo=0.0)
        self.servo_limit_rad = servo_limit or None
        self.input_delay_s = check_scalar('input_delay_s', input_delay_s, lo=0.0)
        self.delay_steps, self.delay_frac = delay_split(self.input_delay_s, self.dt_s)
        self.input_delay_on_s = check_scalar('input_delay_on_s', input_delay_on_s, lo=0.0)
        self._undelayed_row = None
        #: True when the command goes through the delay / servo (``actuator.chain_step``).
        self.chained = self.servo_bandwidth_rad_s is not None or self.input_delay_s > 0.0
        self._rate_step = math.inf
        if self.servo_bandwidth_rad_s is not None and self.servo_rate_limit_rad_s is not None:
            self._rate_step = self.servo_rate_limit_rad_s * self.dt_s
        self._cached_s: float | None = None
        self._Ad = self._Bd = self._row = None
        self.reset()

    def reset(self) -> None:
        """Return to x0 at step 0 and reseed the noise."""
        self.k = 0
        self.x = self._x0.copy()
        self._rng = np.random.default_rng(self.seed)
        #: Servo deflection (rad) at the current step (0 without a servo).
        self.deflection = 0.0
        # u_{k-D-1} .. u_k after the limits; the commands before t = 0 are 0 (trim)
        self._history: deque[float] = deque([0.0] * (self.delay_steps + 2),
                                            maxlen=self.delay_steps + 2)

    def continue_from(self, other: 'PitchPlant') -> None:
        """Take over the state of ``other`` (same delay): x, step, deflection, past commands."""
        if other.delay_steps != self.delay_steps:
            raise ValueError(f'cannot continue a plant delayed {other.delay_steps} samples with '
                             f'one delayed {self.delay_steps}')
        self.x, self.k = other.x.copy(), other.k
        self.deflection = other.deflection
        self._history = deque(other._history, maxlen=other._history.maxlen)

    @property
    def t_s(self) -> float:
        """Return the simulation time of the current state (s)."""
        return self.k * self.dt_s

    def cg_position(self) -> float:
        """c.g. position s at the current time."""
        return self.schedule.position(self.t_s)

    def measure(self) -> np.ndarray:
        """Return the sensed state [alpha, q] at the current step (true state + noise)."""
        if self._noisy:
            return self.x + self._rng.normal(0.0, 1.0, 2) * self.noise_std
        return self.x.copy()

    def _matrices(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        # The matrix exponential is the costly part: redo it only when s changes.
        if s != self._cached_s:
            A, B = pitch_model(s)
            self._Ad, Bd = zoh(A, B, self.dt_s)
            self._Bd = Bd[:, 0]
            self._cached_s = s
        return self._Ad, self._Bd

    def _chain_row(self, s: float, undelayed: bool = False) -> np.ndarray:
        if undelayed:  # before input_delay_on_s: the same chain without the delay's split
            if self._undelayed_row is None or self._undelayed_row[0] != s:
                A, B = pitch_model(s)
                self._undelayed_row = (s, chain_row(A, B, self.dt_s, self.servo_bandwidth_rad_s,
                                                    0.0))
            return self._undelayed_row[1]
        if s != self._cached_s:
            A, B = pitch_model(s)
            self._row = chain_row(A, B, self.dt_s, self.servo_bandwidth_rad_s, self.delay_frac)
            self._cached_s = s
        return self._row

    def step(self, u_rad: float) -> PlantStep:
        """Apply elevator ``u_rad`` over one sample and advance to the next step."""
        u = saturate(check_scalar('u_rad', u_rad), self.u_limit_rad)
        s = self.cg_position()
        if self.chained:
            if self.servo_bandwidth_rad_s is not None:
                u = saturate(u, self.servo_limit_rad)
            hist = self._history
            hist.append(u)
            if self.t_s < self.input_delay_on_s:  # the delay has not begun: no delay, no split
                row, u_cur, u_old = self._chain_row(s, undelayed=True), u, u
            else:
                row, u_cur, u_old = self._chain_row(s), hist[1], hist[0]
            x0, x1, d, _ = chain_step(row, self.x[0], self.x[1], self.deflection, u_cur, u_old,
                                      self._rate_step)
            self.x = np.array([float(x0), float(x1)])
            self.deflection = float(d)
        else:
            # elementwise, as the batched study kernel does (the same bits: cg_mrac.elementwise)
            Ad, Bd = self._matrices(s)
            x0, x1 = float(self.x[0]), float(self.x[1])
            self.x = np.array([Ad[0, 0] * x0 + Ad[0, 1] * x1 + Bd[0] * u,
                               Ad[1, 0] * x0 + Ad[1, 1] * x1 + Bd[1] * u])
        self.k += 1
        elevator = self.deflection if self.servo_bandwidth_rad_s is not None else u
        return PlantStep(u_applied=u, s=s, elevator=elevator)
