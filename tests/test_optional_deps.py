"""A missing optional dependency names the extra that provides it."""

from __future__ import annotations

import sys

import pytest

from auv_envs.optional import require


def _uninstall(monkeypatch, name: str) -> None:
    """Make ``import name`` (and its submodules) fail as if ``name`` were not installed."""
    for mod in [m for m in sys.modules if m == name or m.startswith(name + ".")]:
        monkeypatch.delitem(sys.modules, mod)
    monkeypatch.setitem(sys.modules, name, None)


def test_require_names_the_extra(monkeypatch):
    _uninstall(monkeypatch, "torchrl")
    with pytest.raises(
        ModuleNotFoundError, match=r"make_torchrl_env needs .*'torchrl'.*\[torchrl\]"
    ) as e:
        require("torchrl.envs", "make_torchrl_env")
    assert e.value.name.split(".")[0] == "torchrl"  # the command lines' hint table still maps it


def test_make_torchrl_env_without_torchrl(monkeypatch):
    from auv_envs.integrations.torchrl_env import make_torchrl_env

    _uninstall(monkeypatch, "torchrl")
    with pytest.raises(ModuleNotFoundError, match=r"torch==2.13.0 .*\[torchrl\]"):
        make_torchrl_env("auv_envs/PipelineFollowing-v0")


def test_sb3_vec_env_without_sb3(monkeypatch):
    import auv_envs.vector as vector

    _uninstall(monkeypatch, "stable_baselines3")
    for mod in ("auv_envs.vector.sb3_vec", "auv_envs.vector.sb3_formation"):
        monkeypatch.delitem(sys.modules, mod, raising=False)
    with pytest.raises(ModuleNotFoundError, match=r"make_sb3_vec_env needs .*\[train\]"):
        getattr(vector, "make_sb3_vec_env")  # noqa: B009
    with pytest.raises(ModuleNotFoundError, match=r"FormationSB3VecEnv needs .*\[train\]"):
        getattr(vector, "FormationSB3VecEnv")  # noqa: B009
