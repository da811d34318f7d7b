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
Reference (pilot command) profiles for alpha, evaluated on integer-nanosecond time stamps.

Evaluating on t_ns (not float seconds) makes square-wave edges land on the same sample in the
in-process simulator and in the node graph, whose messages carry integer stamps.
Profiles: 'step' (amplitude from t_start_s), 'square' (+/-amplitude, period_s, starting high at
t_start_s), 'doublet' (+amplitude for period_s/2 then -amplitude for period_s/2 from t_start_s,
then 0), 'sequence' (piecewise constant: sequence = [t0, v0, t1, v1, ...], v_i from t_i on),
'multistep_3211' (the flight-test 3-2-1-1: +amplitude for 3 unit_s, -amplitude for 2, +1, -1,
then 0, repeated every period_s), 'sweep' (amplitude sin of a logarithmic frequency sweep from
sweep_low_rad_s to sweep_high_rad_s over each period_s).

``reference_values`` is the one implementation, on an array of stamps (the batched study
kernel); ``reference_value`` is its single-sample form (the reference node, ``simulate()``).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from cg_common.settings import setting, validate_settings
import numpy as np

__all__ = ['REFERENCE_PROFILES', 'ReferenceSettings', 'reference_value', 'reference_values']

REFERENCE_PROFILES = ('step', 'square', 'doublet', 'sequence', 'multistep_3211', 'sweep')
#: The 3-2-1-1: (start, end, sign) of each pulse in units of unit_s.
_PULSES_3211 = ((0, 3, 1.0), (3, 5, -1.0), (5, 6, 1.0), (6, 7, -1.0))


@dataclass(frozen=True)
class ReferenceSettings:
    """The alpha command r(t) in rad."""

    profile: str = setting('square', 'Reference profile', choices=REFERENCE_PROFILES)
    amplitude_rad: float = setting(0.05, 'Amplitude of step / square wave / doublet', unit='rad',
                                   lo=-1.0, hi=1.0)
    period_s: float = setting(20.0, 'Square-wave period / doublet length', unit='s', lo=0.0,
                              lo_open=True, hi=1.0e5)
    t_start_s: float = setting(0.0, 'Time the command starts', unit='s', lo=0.0, hi=1.0e6)
    sequence: tuple = setting((0.0, 0.0), 'Piecewise-constant command [t0, v0, t1, v1, ...] '
                              '(profile sequence)', unit='s, rad', fixed_length=False)
    unit_s: float = setting(1.0, 'Time unit of the 3-2-1-1 (profile multistep_3211; 7 units '
                            'long, then 0 until the next period)', unit='s', lo=0.0,
                            lo_open=True, hi=1.0e4)
    sweep_low_rad_s: float = setting(0.1, 'Start frequency of the sweep (profile sweep)',
                                     unit='rad/s', lo=0.0, lo_open=True, hi=1.0e4)
    sweep_high_rad_s: float = setting(3.0, 'End frequency of the sweep (profile sweep)',
                                      unit='rad/s', lo=0.0, lo_open=True, hi=1.0e4)

    def __post_init__(self) -> None:
        validate_settings(self)
        seq = tuple(float(v) for v in self.sequence)
        if len(seq) < 2 or len(seq) % 2:
            raise ValueError(f'sequence must hold pairs [t0, v0, t1, v1, ...]; found {list(seq)}')
        times = seq[0::2]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f'sequence times must increase; found {list(times)}')
        if any(abs(v) > 1.0 for v in seq[1::2]):
            raise ValueError(f'sequence values must be within +/-1 rad; found {list(seq[1::2])}')
        object.__setattr__(self, 'sequence', seq)


def reference_values(ref: ReferenceSettings, t_ns) -> np.ndarray:
    """r(t) in rad at the stamps ``t_ns`` (integer nanoseconds since the start; an array)."""
    t_ns = np.asarray(t_ns, dtype=np.int64)
    start_ns = np.int64(int(round(ref.t_start_s * 1e9)))
    if ref.profile == 'sequence':
        out = np.zeros(t_ns.shape)
        for t_i, v_i in zip(ref.sequence[0::2], ref.sequence[1::2]):
            out = np.where(t_ns >= np.int64(int(round(t_i * 1e9))), v_i, out)
        return out
    a = ref.amplitude_rad
    period_ns = np.int64(int(round(ref.period_s * 1e9)))
    phase_ns = t_ns - start_ns
    if ref.profile == 'step':
        out = np.full(t_ns.shape, a)
    elif ref.profile == 'doublet':
        out = np.where(phase_ns >= period_ns, 0.0, np.where(2 * phase_ns < period_ns, a, -a))
    elif ref.profile == 'multistep_3211':
        unit_ns = int(round(ref.unit_s * 1e9))
        cyc = phase_ns % period_ns
        out = np.zeros(t_ns.shape)
        for lo, hi, sign in _PULSES_3211:
            out = np.where((cyc >= lo * unit_ns) & (cyc < hi * unit_ns), sign * a, out)
    elif ref.profile == 'sweep':
        # logarithmic chirp: instantaneous frequency w0 (w1 / w0)^(t / T) over each period T
        w0, w1, T = ref.sweep_low_rad_s, ref.sweep_high_rad_s, ref.period_s
        tau = (phase_ns % period_ns).astype(float) * 1e-9
        if w1 == w0:
            phase = w0 * tau
        else:
            c = math.log(w1 / w0) / T
            phase = w0 / c * np.expm1(c * tau)
        out = a * np.sin(phase)
    else:  # square
        out = np.where(2 * (phase_ns % period_ns) < period_ns, a, -a)
    return np.where(t_ns < start_ns, 0.0, out)


def reference_value(ref: ReferenceSettings, t_ns: int) -> float:
    """r(t) in rad at time ``t_ns`` (integer nanoseconds since the start of the run)."""
    return float(reference_values(ref, np.array([int(t_ns)], dtype=np.int64))[0])
