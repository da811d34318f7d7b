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
Smooth projection operator (Lavretsky & Gibson, arXiv:1112.4232; Lavretsky & Wise 2013, ch. 11).

Convex bound function f(theta) = ((1 + eps_p) |theta|^2 - theta_max^2) / (eps_p theta_max^2):
f <= 0 inside the ball |theta| <= theta_max / sqrt(1 + eps_p), f = 1 on |theta| = theta_max.
Proj(theta, y) = y - (grad f grad f^T / |grad f|^2) y f   if f > 0 and y^T grad f > 0, else y.

In continuous time Proj keeps |theta| <= theta_max. A forward-Euler step can overshoot the sphere
by O(dt^2); ``euler_step`` therefore pulls a step that lands outside back radially onto the
sphere, so |theta| <= theta_max holds exactly after every discrete step.
"""
from __future__ import annotations

import numpy as np

__all__ = ['bound_function', 'euler_step', 'project']


def bound_function(theta: np.ndarray, theta_max: float, eps_p: float) -> tuple[float, np.ndarray]:
    """Return f(theta) and grad f(theta) for the ball of radius ``theta_max``."""
    th = np.asarray(theta, dtype=float)
    denom = eps_p * theta_max ** 2
    f = ((1.0 + eps_p) * float(th @ th) - theta_max ** 2) / denom
    grad = 2.0 * (1.0 + eps_p) * th / denom
    return f, grad


def project(theta: np.ndarray, y: np.ndarray, theta_max: float,
            eps_p: float = 0.1) -> tuple[np.ndarray, bool]:
    """
    Proj(theta, y): the update direction ``y`` with its outward part removed near the bound.

    Returns (projected y, whether the projection was active).
    """
    y = np.asarray(y, dtype=float)
    f, grad = bound_function(theta, theta_max, eps_p)
    g_y = float(grad @ y)
    if f > 0.0 and g_y > 0.0:
        return y - grad * (g_y / float(grad @ grad)) * f, True
    return y, False


def euler_step(theta: np.ndarray, rate: np.ndarray, dt_s: float, theta_max: float,
               eps_p: float = 0.1) -> tuple[np.ndarray, bool]:
    """
    Advance theta by dt Proj(theta, rate), then clip it radially to |theta| <= theta_max.

    Returns (new theta, whether projection or clipping acted).
    """
    y, active = project(theta, rate, theta_max, eps_p)
    new = np.asarray(theta, dtype=float) + dt_s * y
    norm = float(np.sqrt(new @ new))
    if norm > theta_max:
        new = new * (theta_max / norm)
        active = True
    return new, active
