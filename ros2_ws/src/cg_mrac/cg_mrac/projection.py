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

``step_components`` is the one implementation: theta and the rate are given component by
component, each a float (one scenario) or an array over a batch of scenarios
(``cg_mrac.elementwise``); ``project`` and ``euler_step`` are its vector form.
"""
from __future__ import annotations

from typing import Any, Sequence

from cg_mrac.elementwise import ARRAY, Ops, SCALAR
import numpy as np

__all__ = ['bound_function', 'euler_step', 'project', 'step_components']


def bound_function(theta: np.ndarray, theta_max: float, eps_p: float) -> tuple[float, np.ndarray]:
    """Return f(theta) and grad f(theta) for the ball of radius ``theta_max``."""
    th = np.asarray(theta, dtype=float)
    denom = eps_p * theta_max ** 2
    f = ((1.0 + eps_p) * float(th @ th) - theta_max ** 2) / denom
    grad = 2.0 * (1.0 + eps_p) * th / denom
    return f, grad


def step_components(theta: Sequence[Any], rate: Sequence[Any], dt_s: float, theta_max: Any,
                    eps_p: Any, ops: Ops = SCALAR) -> tuple[list[Any], Any]:
    """
    Return theta + dt Proj(theta, rate), clipped radially to |theta| <= theta_max, per component.

    ``theta`` and ``rate`` hold the components of one gain vector (1 or 2 of them), each a float
    or a batch array; ``theta_max`` and ``eps_p`` are floats or arrays over the batch. Returns
    (new components, whether projection or clipping acted).
    """
    denom = eps_p * (theta_max * theta_max)
    sq = theta[0] * theta[0]
    for th in theta[1:]:
        sq = sq + th * th
    f = ((1.0 + eps_p) * sq - theta_max * theta_max) / denom
    c = 2.0 * (1.0 + eps_p) / denom
    grad = [c * th for th in theta]
    g_y = grad[0] * rate[0]
    gg = grad[0] * grad[0]
    for g, y in zip(grad[1:], rate[1:]):
        g_y = g_y + g * y
        gg = gg + g * g
    act = (f > 0.0) & (g_y > 0.0) if ops.batched else (f > 0.0 and g_y > 0.0)
    y = list(rate)
    if ops.anywhere(act):
        if ops.batched:
            with np.errstate(divide='ignore', invalid='ignore'):
                w = g_y / gg * f
        else:
            w = g_y / gg * f
        y = [ops.where(act, yi - g * w, yi) for yi, g in zip(y, grad)]
    new = [th + dt_s * yi for th, yi in zip(theta, y)]
    sq = new[0] * new[0]
    for v in new[1:]:
        sq = sq + v * v
    norm = ops.sqrt(sq)
    over = norm > theta_max
    if ops.anywhere(over):
        if ops.batched:
            with np.errstate(divide='ignore', invalid='ignore'):
                scale = theta_max / norm
        else:
            scale = theta_max / norm
        new = [ops.where(over, v * scale, v) for v in new]
    return new, (act | over) if ops.batched else (act or over)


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
    Advance the vector theta by dt Proj(theta, rate), then clip it to |theta| <= theta_max.

    ``theta``, ``rate``: shape (n,) for one gain vector, or (n, B) for B of them (``theta_max``
    and ``eps_p`` then floats or (B,)). Returns (new theta, whether projection or clipping
    acted: a bool, or (B,) bools).
    """
    th = np.asarray(theta, dtype=float)
    rt = np.asarray(rate, dtype=float)
    if th.ndim == 1:
        new, act = step_components([float(v) for v in th], [float(v) for v in rt], dt_s,
                                   float(theta_max), float(eps_p), SCALAR)
        return np.array(new), bool(act)
    new, act = step_components(list(th), list(rt), dt_s, theta_max, eps_p, ARRAY)
    return np.array(new), np.asarray(act)
