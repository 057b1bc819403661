"""Rollouts of the native batched formation env in TorchRL's multi-agent TensorDict layout.

:class:`FleetCollector` steps one :class:`auv_envs.vector.formation_vector.FormationVectorEnv`
(``N`` scenarios, one batched simulator; same-step auto-reset) with the MAPPO actors of
:mod:`agents.mappo_policy` and returns ``T`` steps as one TensorDict of batch size ``[N, T]``
(time last, as TorchRL's collectors), with one sub-TensorDict per group (``leader``: 1 agent,
``follower``: ``V - 1`` agents), batch size ``[N, T, n_group]``:

* ``(group, "observation")`` ``(obs_dim,)`` float32: the agents' own observations;
* ``(group, "fleet_observation")`` ``(V * obs_dim,)``: the concatenated observations of the
  whole fleet (the centralised critic's input), the same for every agent of the scenario;
* ``(group, "action")``, ``(group, "action_log_prob")``: what the actor sampled;
* ``("next", group, ...)``: ``observation`` and ``fleet_observation`` of the state the action
  led to (for an ended scenario its terminal observation, ``infos["final_obs"]``, not the next
  episode's first), ``reward`` ``(1,)`` (the env's per-agent reward times ``reward_scale``;
  the leader's is the fleet's mean with ``leader_reward="fleet"``), ``done`` (terminated or
  truncated) and ``terminated`` ``(1,)`` bool; so GAE bootstraps a truncated episode from its
  last state and stops at a terminated one.

This is the thin adapter between the simulator and TorchRL's losses: no ``EnvBase``, no
per-scenario Python loop (measured: docs/torchrl.md). The leader's motion is
:class:`agents.AnalyticPolicy`'s (reset per scenario at its auto-reset). With a ``residual``
part (:func:`agents.mappo_policy.follower_residual`) the follower actor's sampled action is the
correction (what its log-probability is of) and the env flies
:func:`agents.mappo_policy.compose_followers` of it, as :class:`agents.MAPPOPolicy` does.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from agents.mappo_policy import GROUPS, FleetLayout, compose_followers
from auv_envs.core.validation import check_choice

__all__ = ["FleetCollector", "LEADER_REWARDS"]

#: the leader's training reward: its own per-agent reward, or the fleet's mean
LEADER_REWARDS = ("own", "fleet")


class FleetCollector:
    """``steps(T)`` rollouts of ``venv`` under ``actors`` (module docstring).

    Keeps the env's state between calls (an episode runs on across iterations). Counts the
    completed episodes' unscaled returns (the followers' mean) and lengths."""

    def __init__(
        self,
        venv,
        actors: dict[str, Any],
        layout: FleetLayout,
        leader_variant: str = "paper",
        reward_scale: float = 1.0,
        leader_reward: str = "fleet",
        seed: int = 0,
        residual=None,
    ):
        from agents.analytic_policy import AnalyticPolicy

        check_choice("leader_reward", leader_reward, LEADER_REWARDS)
        self.venv, self.actors, self.layout = venv, actors, layout
        self.reward_scale = float(reward_scale)
        self.leader_reward = leader_reward
        self.analytic = AnalyticPolicy(venv, variant=leader_variant)
        self.residual = residual
        self.obs, _ = venv.reset(seed=seed)
        self.analytic.reset(seed)
        if residual is not None:
            residual.reset()
        N = venv.num_envs
        self._ret = np.zeros(N)
        self._len = np.zeros(N, dtype=np.int64)
        self.episode_returns: list[float] = []
        self.episode_lengths: list[int] = []
        self.env_time_s = 0.0

    def _groups(self, obs: np.ndarray) -> dict[str, dict[str, Any]]:
        import torch

        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        N, V, D = x.shape
        fleet = x.reshape(N, 1, V * D)
        return {
            "leader": {"observation": x[:, :1], "fleet_observation": fleet},
            "follower": {
                "observation": x[:, 1:],
                "fleet_observation": fleet.expand(N, V - 1, V * D),
            },
        }

    def _td(self, groups: dict[str, dict[str, Any]]):
        from tensordict import TensorDict

        N = self.venv.num_envs
        return TensorDict(
            {
                g: TensorDict(v, batch_size=[N, self.layout.group_size(g)])
                for g, v in groups.items()
            },
            batch_size=[N],
        )

    def steps(self, T: int):
        """``T`` steps of every scenario as a TensorDict ``[N, T]`` (module docstring)."""
        import torch
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        N, L = self.venv.num_envs, self.layout
        frames = []
        for _ in range(T):
            td = self._td(self._groups(self.obs))
            with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
                for g in GROUPS:
                    self.actors[g](td)
            t0 = time.perf_counter()
            obs64 = np.asarray(self.obs, dtype=np.float64)
            motion = self.analytic.act(obs64)[:, 0, : L.n_motion]
            follower = compose_followers(self.residual, obs64, td["follower", "action"].numpy())
            acts = L.assemble(motion, td["leader", "action"].numpy(), follower)
            obs, rew, term, trunc, infos = self.venv.step(acts)
            done = term[:, 0] | trunc[:, 0]
            if done.any():
                self.analytic.reset(envs=done)
                if self.residual is not None:
                    self.residual.reset(envs=done)
            self.env_time_s += time.perf_counter() - t0
            nxt = self._groups(infos["final_obs"])
            scaled = rew * self.reward_scale
            lead_r = scaled.mean(axis=1) if self.leader_reward == "fleet" else scaled[:, 0]
            rewards = {"leader": lead_r[:, None], "follower": scaled[:, 1:]}
            for g in GROUPS:
                n = L.group_size(g)
                nxt[g]["reward"] = torch.as_tensor(rewards[g], dtype=torch.float32)[..., None]
                d = torch.as_tensor(done)[:, None, None].expand(N, n, 1)
                nxt[g]["done"] = d.clone()
                nxt[g]["terminated"] = torch.as_tensor(term[:, 0])[:, None, None].expand(N, n, 1)
            step = td.select(*[(g, k) for g in GROUPS for k in (
                "observation", "fleet_observation", "action", "action_log_prob")])  # fmt: skip
            step["next"] = self._td(nxt)
            frames.append(step)
            self._ret += rew[:, 1:].mean(axis=1)
            self._len += 1
            for i in np.flatnonzero(done):
                self.episode_returns.append(float(self._ret[i]))
                self.episode_lengths.append(int(self._len[i]))
            self._ret[done] = 0.0
            self._len[done] = 0
            self.obs = obs
        return torch.stack(frames, dim=1)
