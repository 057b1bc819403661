"""Sampled-data versions of the continuous laws: the command a law holds over one env step.

The env holds each action for its whole step ``dt`` (a zero-order hold). The paper's laws are
continuous: evaluated once and held for ``dt``, a yaw-rate command with closed-loop poles near
1 rad/s is an explicit Euler step of the closed loop, which goes unstable between dt 1.25 and
2 s (docs/method.md, section 9). Here the law is discretised for the step it acts over:

* **outer laws** (yaw-rate command, :func:`step_average`): the law's closed loop is predicted
  over the step on the kinematic error model, at ``n = ceil(dt / MAX_PREDICTION_STEP_S)``
  explicit Euler substeps of ``h = dt / n`` (frozen curvature, the speed command held, the
  speed following ``v_t' = k3 (v_cmd - v_t)``), and the held command is the **average** of the
  law's command along that prediction: the vehicle's heading at the end of the step is the
  continuous law's (to the prediction's accuracy). Internal states with a rate (the current
  estimate, the ILOS integral) are advanced along the prediction and their average rate is
  returned, so the caller's ``x + dt x'`` lands where the substeps did.
* **inner loop**: the dynamic model's inner loop (``DynamicModel.inner_loop``) is not
  sampled; its force is held. Its yaw-rate loop (gain 5 1/s) held over the step bounds the
  dynamic model's accepted step (``MAX_DYNAMIC_DT_S = 0.6 s`` in :mod:`auv_envs.core.config`,
  measured with the directionally stable model). Averaging the inner loop's force along its
  predicted response (tried with the earlier, open-loop unstable model)
  kept the speed laws and ILOS settled up to 1 s but left the current-aware law in a 0.2 m
  limit cycle at 0.5 s, so it is not used.

With ``dt <= MAX_PREDICTION_STEP_S`` (one substep) both are the continuous law evaluated once,
bit for bit: the default dt 0.1 s and everything measured at it are unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

__all__ = [
    "MAX_PREDICTION_STEP_S",
    "prediction_substeps",
    "step_average",
]

#: the longest substep of the prediction (s): the env's default step, the paper's figures' step
MAX_PREDICTION_STEP_S = 0.1

#: law(state, s_dot) -> (yaw-rate command (rad/s), speed command (m/s), {name: rate of
#: state[name]})
Law = Callable[[dict, np.ndarray], tuple[np.ndarray, np.ndarray, dict]]


def prediction_substeps(dt_s: float) -> int:
    """Number of prediction substeps for a step ``dt_s`` (s): ``ceil(dt / 0.1 s)``, >= 1."""
    return max(1, math.ceil(dt_s / MAX_PREDICTION_STEP_S - 1e-9))


def step_average(
    law: Law, state: dict, curvature: np.ndarray, k1: float, k3: float, dt_s: float
) -> tuple[np.ndarray, np.ndarray, dict]:
    """The commands to hold over a step ``dt_s`` (s) and the average rates of the law's states.

    ``state`` holds ``s_e``, ``y_e`` (m), ``psi_e`` (rad, course error), ``v_t`` (m/s) and
    optionally ``path_angle`` (rad, psi_F), ``estimate`` (``(..., 2)`` m/s, an estimated
    current, east/north: it drifts the predicted errors, and is a state of the law) and any
    other state of the law (``delta_s``, ``y_int``, ...). ``law(state, s_dot)`` returns the
    yaw-rate and speed commands and ``{name: rate}`` for the states it integrates. Error
    kinematics (docs/method.md, section 4): ``s' = k1 s_e + v_t cos psi_e``, ``s_e' = -s'(1 -
    c y_e) + v_t cos psi_e + U``, ``y_e' = -c s' s_e + v_t sin psi_e + V``, ``psi_e' = r - c
    s'``, ``psi_F' = c s'``, ``v_t' = k3 (v_cmd - v_t)``; ``c`` the curvature at the step's
    start, ``U, V`` the estimate's along/cross-track components (0 without one). Returns the
    averages of the commands and of the rates over the substeps; one substep (``dt_s <=
    MAX_PREDICTION_STEP_S``): ``law(state, s_dot)`` itself.
    """
    n = prediction_substeps(dt_s)
    x = dict(state)
    s_dot = k1 * x["s_e"] + x["v_t"] * np.cos(x["psi_e"])
    r, v, rates = law(x, s_dot)
    if n == 1:
        return r, v, rates
    h = dt_s / n
    r_sum, v_sum, rate_sum = r, v, dict(rates)
    for j in range(1, n + 1):
        s_e, y_e, psi_e, v_t = x["s_e"], x["y_e"], x["psi_e"], x["v_t"]
        turn = curvature * s_dot
        drift_t = drift_n = 0.0
        if "estimate" in x:
            cf, sf = np.cos(x["path_angle"]), np.sin(x["path_angle"])
            c = x["estimate"]
            drift_t = c[..., 0] * cf + c[..., 1] * sf
            drift_n = c[..., 1] * cf - c[..., 0] * sf
        x["s_e"] = s_e + h * (-s_dot * (1.0 - curvature * y_e) + v_t * np.cos(psi_e) + drift_t)
        x["y_e"] = y_e + h * (-turn * s_e + v_t * np.sin(psi_e) + drift_n)
        x["psi_e"] = psi_e + h * (r - turn)
        x["v_t"] = v_t + h * k3 * (v - v_t)
        if "path_angle" in x:
            x["path_angle"] = x["path_angle"] + h * turn
        for name, rate in rates.items():
            x[name] = x[name] + h * rate
        if j == n:
            break
        s_dot = k1 * x["s_e"] + x["v_t"] * np.cos(x["psi_e"])
        r, v, rates = law(x, s_dot)
        r_sum, v_sum = r_sum + r, v_sum + v
        rate_sum = {k: rate_sum[k] + value for k, value in rates.items()}
    return r_sum / n, v_sum / n, {k: value / n for k, value in rate_sum.items()}
