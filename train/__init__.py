"""Training programs of auv_envs (they import ``agents`` and ``baselines``)."""

from auv_envs.package_check import require_own_packages

#: marks the package as the project's own (auv_envs.package_check)
__project__ = "auv_envs"

require_own_packages("agents", "baselines")
