"""SB3 ``VecEnv`` for learning the leader's transmit gate (env kind ``leader_gate``).

``LeaderGateVecEnv(num_envs, spec=GateSpec(...), **formation_options)`` runs ``num_envs``
formation scenarios (one batched :class:`auv_envs.tasks.FormationTask`; ``formation_v0``
keyword options) in which every vehicle flies :class:`agents.AnalyticPolicy`'s law and only the
leading vehicle's broadcast decision is learned (:mod:`agents.learned_gate`: the features, the
safety rules, the reward). One slot per scenario:

* observation ``(num_envs, len(GATE_FEATURES))`` float32 in ``[-1, 1]``; action ``Discrete(2)``
  (1: ask to send now; the first message and the heartbeat are sent whatever it says, and a
  request is sent only when the channel allows it, so an action changes nothing at such steps);
* reward ``-formation_weight * E - bits_weight * bits / (bandwidth dt)`` (``E``: the followers'
  prediction error after the step, or their mean |Delta s|, by ``GateSpec.objective``; see
  :mod:`agents.learned_gate`), from the task's ``bits_sent`` info and the mirror;
* a finished scenario (terminated or truncated) is reset in the same step, its dict holding
  ``terminal_observation``, ``TimeLimit.truncated``, ``lost`` and ``episode`` (SB3's ``Monitor``
  keys); every dict holds the step's ``bits_sent`` (bits put on the channel by all vehicles),
  ``mean_abs_delta_s_m`` (the followers') and ``abs_prediction_error_m`` (``|e|`` after the
  step, of the scenario's leading vehicle).

Seeds: ``seed(s)`` then ``reset()``: scenario ``i`` starts from ``s + i``; every later episode of
scenario ``i`` takes the next draw of its own generator.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from agents.analytic_policy import AnalyticPolicy
from agents.learned_gate import GATE_FEATURES, GateSpec, LearnedGateCore, gate_features
from auv_envs.envs._common import check_seed, draw_seed

__all__ = ["LeaderGateVecEnv"]


class LeaderGateVecEnv(VecEnv):
    """The leader's transmit gate as an SB3 VecEnv (module docstring)."""

    def __init__(self, num_envs: int = 16, spec: GateSpec | None = None, **options: Any):
        from auv_envs.tasks.formation import FormationTask
        from auv_envs.tasks.options import FormationOptions

        self.spec = spec if spec is not None else GateSpec()
        opts = FormationOptions.from_kwargs(**options)
        if not opts.transmit_gate:
            raise ValueError("the leader_gate env needs transmit_gate=True (the default)")
        self.task = FormationTask(opts, num_envs=num_envs)
        if self.task.n_agents < 2:
            raise ValueError("the leader_gate env needs at least one follower")
        self.analytic = AnalyticPolicy(self.task, variant=self.spec.variant)
        t = self.task
        source = t.message_values if t._hand_fields else None  # a hand-made multi-value message
        self.gate = LearnedGateCore(self.analytic.core, t.options, t.layout, t.action_map,
                                    self.spec.max_interval_s, message_source=source)  # fmt: skip
        self._bits_scale = 1.0 / (float(t.sim.channel.config.bandwidth_bps) * t.dt_s)
        n = len(GATE_FEATURES)
        obs_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.render_mode = None
        super().__init__(t.num_envs, obs_space, spaces.Discrete(2))
        self._gens: list[Any] = [None] * self.num_envs
        self._obs: np.ndarray | None = None
        self._pre: dict[str, Any] | None = None
        self._actions: np.ndarray | None = None
        self._ep_return = np.zeros(self.num_envs)
        self._ep_length = np.zeros(self.num_envs, dtype=np.int64)
        self._t0 = time.time()

    # ------------------------------------------------------------------ helpers
    def _episode_seeds(self, idx: np.ndarray, given: Sequence[int | None] | None) -> np.ndarray:
        out = np.empty(len(idx), dtype=np.int64)
        for j, i in enumerate(idx.tolist()):
            s = None if given is None else given[i]
            if s is not None:
                self._gens[i] = out[j] = check_seed(s)
                continue
            g = self._gens[i]
            if not isinstance(g, np.random.Generator):
                g, _ = seeding.np_random(g)
                self._gens[i] = g
            out[j] = draw_seed(g)
        return out

    def _features(self) -> np.ndarray:
        """Features of the leading vehicle of every scenario (prepares the next decision);
        ``self._error``: its prediction error (m)."""
        self._pre = self.gate.prepare(self._obs)
        f = gate_features(self.gate, self._pre)
        E, V = self.num_envs, self.task.n_agents
        lead = self._pre["leading"].reshape(E, V)
        row = np.where(lead.any(axis=1), lead.argmax(axis=1), 0)
        self._error = self._pre["error"].reshape(E, V)[np.arange(E), row]
        return f.reshape(E, V, -1)[np.arange(E), row].astype(np.float32)

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seeds = self._episode_seeds(np.arange(self.num_envs), self._seeds)
        self._obs, _ = self.task.reset(seeds=seeds)
        self.gate.reset()
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._features()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        if self._actions is None or self._pre is None:
            raise RuntimeError("step_wait() needs reset() and then step_async(actions)")
        a = np.asarray(self._actions).reshape(-1)
        self._actions = None
        if a.shape != (self.num_envs,) or not np.isin(a, (0, 1)).all():
            raise ValueError(f"actions must be {self.num_envs} values in {{0, 1}}, got {a!r}")
        V = self.task.n_agents
        want = np.repeat(a.astype(bool)[:, None], V, axis=1).reshape(-1)
        acts = self.gate.commit(self._pre, self.gate.forced(self._pre) | want)
        self._obs, _, term, trunc, infos = self.task.step(acts)
        ds = np.abs(infos["formation_error"][:, 1:]).mean(axis=1)
        bits = infos["bits_sent"].sum(axis=1)
        features = self._features()  # of the state after the step (the next decision's)
        err = np.abs(self._error)
        cost = err if self.spec.objective == "information" else ds
        rew = -self.spec.formation_weight * cost - self.spec.bits_weight * bits * self._bits_scale
        self._ep_return += rew
        self._ep_length += 1
        lost = np.asarray(infos["lost"]).any(axis=1)
        cols = zip(bits.tolist(), ds.tolist(), err.tolist(), strict=True)
        dicts = [{"bits_sent": b, "mean_abs_delta_s_m": d, "abs_prediction_error_m": e}
                 for b, d, e in cols]  # fmt: skip
        done = np.asarray(term | trunc)
        if done.any():
            idx = np.flatnonzero(done)
            terminal = features  # the last observation of the finished scenarios
            obs, _ = self.task.reset(seeds=self._episode_seeds(idx, None), mask=done)
            self._obs = obs
            self.gate.reset(envs=done)
            now = round(time.time() - self._t0, 6)
            for i in idx.tolist():
                d = dicts[i]
                d["terminal_observation"] = terminal[i].copy()
                d["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                d["lost"] = bool(lost[i])
                d["episode"] = {"r": float(self._ep_return[i]), "l": int(self._ep_length[i]),
                                "t": now}  # fmt: skip
            self._ep_return[done] = 0.0
            self._ep_length[done] = 0
            features = self._features()
        return features, rew.astype(np.float32), done, dicts

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs):
        result = getattr(self, method_name)(*args, **kwargs)
        return [result] * len(list(self._get_indices(indices)))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None):
        return [wrapper_class is Monitor] * len(list(self._get_indices(indices)))
