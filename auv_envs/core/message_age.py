"""How the observations encode the age of the last message a vehicle received (s).

An observation's ``age_k`` component is ``age / AGE_SCALE`` clipped to ``[0, AGE_BOUND]``, so
ages from ``AGE_BOUND * AGE_SCALE`` = 64 s on are saturated (unknown beyond). The envs encode it
(:mod:`auv_envs.tasks.observations`); the analytic controller decodes it
(:mod:`auv_envs.control.analytic`), below the envs, so the constants live below both.
"""

from __future__ import annotations

__all__ = ["AGE_BOUND", "AGE_SCALE"]

#: seconds of message age per unit of the observation's ``age_k`` component
AGE_SCALE = 4.0
#: the largest ``age_k`` (the observation saturates at ``AGE_BOUND * AGE_SCALE`` s)
AGE_BOUND = 16.0
