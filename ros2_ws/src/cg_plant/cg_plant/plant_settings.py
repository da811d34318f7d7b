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

"""Plant tunables (flat, so that each is one ROS parameter of the plant node)."""
from __future__ import annotations

from dataclasses import dataclass
import math

from cg_common.node_settings import dt_setting
from cg_common.settings import setting, validate_settings
from cg_plant.plant import PitchPlant
from cg_plant.schedule import CgSchedule, ConstantCg, LinearDriftCg, StepCg

__all__ = ['ADMIRE_SERVO', 'PlantSettings']

#: ADMIRE's elevon actuator below Mach 0.5: first-order lag of time constant 0.05 s (bandwidth
#: 20 rad/s), +/-30 deg at 150 deg/s (Haerkegaard, Backstepping and Control Allocation with
#: Applications to Flight Control, PhD thesis 820, Linkoeping University 2003, sec. 2.4 and
#: Table 2.4; the same 20 rad/s and 150 deg/s are in the ADMIRE simulation's own files). The
#: defaults of the servo settings; the servo itself is off by default.
ADMIRE_SERVO = {'servo_bandwidth_rad_s': 20.0, 'servo_rate_limit_rad_s': math.radians(150.0),
                'servo_limit_rad': math.radians(30.0)}


@dataclass(frozen=True)
class PlantSettings:
    """
    Sample time, c.g. schedule, sensor noise, elevator limit, servo and delay of the plant.

    c.g. schedule: 'constant' holds cg_s_start; 'linear' drifts from cg_s_start at cg_t_start_s to
    cg_s_end at cg_t_end_s (fuel burn); 'step' jumps from cg_s_start to cg_s_end at cg_t_start_s
    (store release). Elevator path (``cg_plant.actuator``): the command, limited to
    u_limit_rad, is delayed by input_delay_s and, with servo_enabled, moves the deflection through
    a first-order servo (servo_bandwidth_rad_s, servo_rate_limit_rad_s, servo_limit_rad; the
    defaults are ADMIRE's elevon actuator, ``ADMIRE_SERVO``). Servo and delay are off by default.
    """

    dt_s: float = dt_setting()
    cg_schedule: str = setting('constant', 'c.g. schedule kind',
                               choices=('constant', 'linear', 'step'))
    cg_s_start: float = setting(0.0, 'c.g. position (0 forward, 1 aft) at the start', lo=0.0,
                                hi=1.0)
    cg_s_end: float = setting(1.0, 'c.g. position at the end of a drift / after a step', lo=0.0,
                              hi=1.0)
    cg_t_start_s: float = setting(0.0, 'Start of the drift / time of the step', unit='s', lo=0.0,
                                  hi=1.0e6)
    cg_t_end_s: float = setting(300.0, 'End of the drift', unit='s', lo=0.0, hi=1.0e6)
    noise_alpha_rad: float = setting(0.0, 'Sensor noise std on alpha', unit='rad', lo=0.0,
                                     hi=0.1)
    noise_q_rad_s: float = setting(0.0, 'Sensor noise std on q', unit='rad/s', lo=0.0, hi=1.0)
    seed: int = setting(0, 'Seed of the sensor noise generator', lo=0, hi=2 ** 31 - 1,
                        read_only=True)
    u_limit_rad: float = setting(0.0, 'Elevator position limit (0: none)', unit='rad', lo=0.0,
                                 hi=1.0)
    servo_enabled: bool = setting(False, 'First-order elevator servo between the command and '
                                  'the airframe (false: the deflection is the command)',
                                  read_only=True)
    servo_bandwidth_rad_s: float = setting(
        ADMIRE_SERVO['servo_bandwidth_rad_s'], 'Servo bandwidth omega: deflection / command = '
        'omega / (s + omega) (ADMIRE: 20, time constant 0.05 s)', unit='rad/s', lo=0.0,
        lo_open=True, hi=1.0e4, read_only=True)
    servo_rate_limit_rad_s: float = setting(
        ADMIRE_SERVO['servo_rate_limit_rad_s'], 'Servo rate limit (0: none; ADMIRE elevons: '
        '150 deg/s)', unit='rad/s', lo=0.0, hi=100.0, read_only=True)
    servo_limit_rad: float = setting(
        ADMIRE_SERVO['servo_limit_rad'], 'Servo deflection limit, on its command (0: none; ADMIRE '
        'elevons below Mach 0.5: 30 deg)', unit='rad', lo=0.0, hi=1.0, read_only=True)
    input_delay_s: float = setting(0.0, 'Pure delay of the elevator command (0: none); whole '
                                   'samples are a FIFO, a fraction of dt_s is split over two '
                                   'samples (exact ZOH)', unit='s', lo=0.0, hi=1.0,
                                   read_only=True)
    input_delay_on_s: float = setting(0.0, 'Time the input delay begins (0: from the start; '
                                      'later: the delay appears in flight, e.g. once the '
                                      'adaptive gains have converged)', unit='s', lo=0.0,
                                      hi=1.0e6, read_only=True)

    def __post_init__(self) -> None:
        validate_settings(self)
        if self.cg_schedule == 'linear' and self.cg_t_end_s <= self.cg_t_start_s:
            raise ValueError(f'cg_t_end_s ({self.cg_t_end_s}) must be > cg_t_start_s '
                             f'({self.cg_t_start_s}) for a linear c.g. drift')

    @property
    def dt_ns(self) -> int:
        """Sample time in whole nanoseconds (stamps are k * dt_ns)."""
        return int(round(self.dt_s * 1e9))

    def schedule(self) -> CgSchedule:
        """Return the c.g. schedule these settings describe."""
        if self.cg_schedule == 'linear':
            return LinearDriftCg(self.cg_s_start, self.cg_s_end, self.cg_t_start_s,
                                 self.cg_t_end_s)
        if self.cg_schedule == 'step':
            return StepCg(self.cg_s_start, self.cg_s_end, self.cg_t_start_s)
        return ConstantCg(self.cg_s_start)

    def make_plant(self) -> PitchPlant:
        """Return a fresh plant at x = 0 with these settings."""
        servo = {}
        if self.servo_enabled:
            servo = {'servo_bandwidth_rad_s': self.servo_bandwidth_rad_s,
                     'servo_rate_limit_rad_s': self.servo_rate_limit_rad_s or None,
                     'servo_limit_rad': self.servo_limit_rad or None}
        return PitchPlant(self.dt_s, self.schedule(),
                          noise_std=(self.noise_alpha_rad, self.noise_q_rad_s), seed=self.seed,
                          u_limit_rad=self.u_limit_rad or None, input_delay_s=self.input_delay_s,
                          input_delay_on_s=self.input_delay_on_s, **servo)
