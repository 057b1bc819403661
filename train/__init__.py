"""Training programs of auv_envs (they import ``agents`` and ``baselines``)."""

#: marks the package as the project's own (auv_envs.package_check); set before any import
__project__ = "auv_envs"

from auv_envs.package_check import require_own_packages  # noqa: E402

require_own_packages("agents", "baselines")
