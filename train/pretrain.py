"""Expert-initialised PPO: behaviour cloning (optionally DAgger) from the analytic law.

The config's ``pretrain:`` section (:class:`PretrainSpec`, every key checked) makes
``train.train_sb3`` warm-start the PPO policy before its first rollout:

1. **Expert data.** The analytic law (:class:`agents.AnalyticPolicy`, the tuned gains of
   ``baselines/configs/tuned/analytic.yaml`` or the paper's) flies the *training* VecEnv for
   ``steps`` transitions, acting on the env's own observations (so on the dynamic vehicle model
   through its inner loop, on forces and moment); every observation is stored with the
   expert's action (normalised, in [-1, 1]) and the reward the learner would see (scaled by the
   run's reward normalisation, whose statistics this warms up).
2. **Behaviour cloning.** A short loop on SB3's own policy (no extra library): ``epochs``
   passes of Adam over minibatches minimising the mean squared error between the policy's
   *mean* action (the Gaussian's mean, before SB3's clipping) and the expert's action; with
   ``value: true`` the value head is fitted in the same loop to the discounted returns of the
   expert episodes (so PPO's first advantages are not those of an untrained critic). The
   Gaussian's log-std is then set to ``log_std`` (a small exploration noise around the cloned
   law: PPO's first rollouts stay near the expert).
3. **DAgger** (``dagger_rounds`` > 0): each round the cloned policy flies ``dagger_steps``
   transitions (sampling its Gaussian), the expert labels every observation the learner
   visited (its state, the current estimate of ``current_aware``, follows the learner's
   episode), the labels join the data set and step 2 runs again on all of it.

The figures (:func:`pretrain`'s return value, saved as ``pretrain.json`` and in ``eval.json``'s
``training.pretrain``): the action MSE to the expert on held-out observations (the episodes of
the last ``holdout_envs`` sub-envs, never trained on) before and after cloning, the same for a
constant prediction (the mean expert action: the variance to beat), losses per epoch and the
wall time. Then PPO fine-tunes as configured.

Why not the ``imitation`` library: ``imitation`` 1.0.1 (the newest) pins
``stable-baselines3<2.3`` and ``gymnasium<1.0`` (``pip install imitation --dry-run`` would
downgrade SB3 2.9 to 2.2.1 and gymnasium 1.4 to 0.29.1), so it cannot be installed beside this
package's pins; the loop here is the few lines of its BC trainer that matter for a Gaussian MLP
policy.

Supported: ``algo.name: PPO`` on ``env.kind: pipeline`` with observations not normalised (the
expert reads raw observations; with ``normalize_observation`` the learner's would differ).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from auv_envs.core.validation import check_range

__all__ = ["PRETRAIN_KINDS", "PretrainSpec", "behaviour_clone", "collect", "pretrain"]

#: env kinds whose training VecEnv the analytic expert can fly
PRETRAIN_KINDS = ("pipeline",)


@dataclass(frozen=True)
class PretrainSpec:
    """The ``pretrain:`` section (module docstring); defaults in brackets."""

    expert: str = "analytic"  #: the expert policy (only the analytic law)
    gains: str = "tuned"  #: ``tuned`` (baselines/configs/tuned/analytic.yaml) or ``paper``
    variant: str = "feedforward"  #: the speed law of the expert
    path_variant: str = "paper"  #: ``paper`` or ``current_aware`` (integral current estimate)
    steps: int = 100_000  #: expert transitions (over all sub-envs)
    epochs: int = 20  #: passes over the data set per fit
    batch_size: int = 1024
    learning_rate: float = 1e-3  #: Adam's step size of the cloning loop
    log_std: float = -2.0  #: the policy's log-std after cloning (std 0.14 in [-1, 1])
    value: bool = True  #: also fit the value head to the expert's discounted returns
    dagger_rounds: int = 0
    dagger_steps: int = 50_000  #: learner transitions per DAgger round
    holdout_envs: int = 2  #: sub-envs whose episodes are held out of the fit (for its MSE)

    @classmethod
    def from_mapping(cls, raw: Mapping[str, Any] | None) -> PretrainSpec:
        """The spec of a config's ``pretrain`` mapping; ``ValueError`` naming a bad key or value."""
        from baselines.config_files import check_keys, check_min_int

        if raw is None:
            raw = {}
        if not isinstance(raw, Mapping):
            raise ValueError(f"'pretrain' must be a mapping, got {type(raw).__name__}")
        raw = dict(raw)
        check_keys("pretrain", raw, {f.name for f in fields(cls)})
        choices = {
            "expert": ("analytic",),
            "gains": ("tuned", "paper"),
            "variant": ("paper", "feedforward"),
            "path_variant": ("paper", "current_aware"),
        }
        for key, ok in choices.items():
            if key in raw and raw[key] not in ok:
                raise ValueError(f"pretrain.{key} must be one of {list(ok)}, got {raw[key]!r}")
        for key, low in (("steps", 1), ("epochs", 1), ("batch_size", 1), ("dagger_rounds", 0),
                         ("dagger_steps", 1), ("holdout_envs", 0)):  # fmt: skip
            if key in raw:
                raw[key] = check_min_int(f"pretrain.{key}", raw[key], low)
        if "learning_rate" in raw:
            raw["learning_rate"] = check_range(
                "pretrain.learning_rate", raw["learning_rate"], 1e-7, 1.0, low_inclusive=True
            )
        if "log_std" in raw:
            raw["log_std"] = check_range("pretrain.log_std", raw["log_std"], -5.0, 1.0)
        if "value" in raw and not isinstance(raw["value"], bool):
            raise ValueError(f"pretrain.value must be true or false, got {raw['value']!r}")
        return cls(**raw)

    def check_run(self, cfg: Mapping[str, Any]) -> None:
        """``ValueError`` when the run cannot be warm-started (kind, algorithm, normalisation,
        too few sub-envs for the held-out ones)."""
        kind = cfg["env"]["kind"]
        if kind not in PRETRAIN_KINDS:
            raise ValueError(
                f"pretrain applies to env.kind {' or '.join(PRETRAIN_KINDS)} (the analytic "
                f"expert flies its VecEnv), got {kind!r}"
            )
        if str(cfg["algo"]["name"]).upper() != "PPO":
            raise ValueError(f"pretrain applies to algo.name PPO, got {cfg['algo']['name']!r}")
        if cfg.get("normalize_observation"):
            raise ValueError(
                "pretrain needs normalize_observation: false (the expert reads the raw "
                "observations the policy would see normalised)"
            )
        if self.holdout_envs >= int(cfg["num_envs"]):
            raise ValueError(
                f"pretrain.holdout_envs must be below num_envs ({cfg['num_envs']}), "
                f"got {self.holdout_envs}"
            )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _expert(spec: PretrainSpec, venv):
    """The analytic expert on the training VecEnv ``venv`` (gains per ``spec.gains``)."""
    from agents import AnalyticPolicy

    kw: dict[str, Any] = {}
    if spec.gains == "tuned":
        from baselines.tune import _with_k1, load_tuned

        kw = load_tuned("analytic")
        task = getattr(venv, "task", None) or venv.get_attr("task", [0])[0]
        kw["path_gains"] = _with_k1(kw["path_gains"], task)
    return AnalyticPolicy(venv, variant=spec.variant, path_variant=spec.path_variant, **kw)


def collect(venv, expert, steps: int, actor=None) -> dict[str, np.ndarray]:
    """Fly ``venv`` for ``ceil(steps / num_envs)`` vector steps; ``actor(obs) -> actions``
    chooses the actions (None: the expert's), the expert labels every observation. Returns
    arrays ``(T, N, ...)``: ``obs``, ``expert`` (its actions), ``rewards`` (as the learner sees
    them), ``dones``."""
    n = int(venv.num_envs)
    T = max(1, math.ceil(steps / n))
    obs = venv.reset()
    expert.reset()
    out = {"obs": [], "expert": [], "rewards": [], "dones": []}
    for _ in range(T):
        label = np.asarray(expert.act(obs), dtype=np.float32)
        action = label if actor is None else np.asarray(actor(obs), dtype=np.float32)
        nxt, rew, dones, _ = venv.step(np.clip(action, -1.0, 1.0))
        out["obs"].append(np.asarray(obs, dtype=np.float32))
        out["expert"].append(label)
        out["rewards"].append(np.asarray(rew, dtype=np.float32))
        out["dones"].append(np.asarray(dones, dtype=bool))
        if np.any(dones):
            expert.reset(envs=np.asarray(dones, dtype=bool))
        obs = nxt
    return {k: np.stack(v) for k, v in out.items()}


def discounted_returns(rewards: np.ndarray, dones: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = r_t + gamma G_{t+1}`` per sub-env, restarting after a done; ``(T, N)``. The
    episodes cut by the end of the data have no bootstrap (see :func:`_value_mask`)."""
    g = np.zeros_like(rewards)
    acc = np.zeros(rewards.shape[1], dtype=rewards.dtype)
    for t in range(rewards.shape[0] - 1, -1, -1):
        acc = rewards[t] + gamma * acc * (~dones[t])
        g[t] = acc
    return g


def _value_mask(dones: np.ndarray, gamma: float) -> np.ndarray:
    """Steps whose return is not cut short by the end of the data: all but the last
    ``3 / (1 - gamma)`` steps of each sub-env's unfinished final episode."""
    T = dones.shape[0]
    horizon = int(3.0 / max(1.0 - gamma, 1e-3))
    mask = np.ones(dones.shape, dtype=bool)
    for i in range(dones.shape[1]):
        ends = np.flatnonzero(dones[:, i])
        last_end = ends[-1] if ends.size else -1
        mask[max(last_end + 1, T - horizon) :, i] = False
    return mask


def _mean_actions(policy, obs):
    """The Gaussian's mean action and the value of ``obs`` (torch tensors) under SB3's policy."""
    features = policy.extract_features(obs)
    if policy.share_features_extractor:
        latent_pi, latent_vf = policy.mlp_extractor(features)
    else:
        pi_f, vf_f = features
        latent_pi = policy.mlp_extractor.forward_actor(pi_f)
        latent_vf = policy.mlp_extractor.forward_critic(vf_f)
    return policy.action_net(latent_pi), policy.value_net(latent_vf).squeeze(-1)


def action_mse(policy, obs: np.ndarray, target: np.ndarray) -> float:
    """Mean squared error of ``policy``'s mean action to ``target`` on ``obs`` (``(M, D)``)."""
    import torch

    if obs.shape[0] == 0:
        return math.nan
    with torch.no_grad():
        o = torch.as_tensor(obs, device=policy.device)
        mean, _ = _mean_actions(policy, o)
        return float(((mean.cpu().numpy() - target) ** 2).mean())


def behaviour_clone(
    policy,
    obs: np.ndarray,
    actions: np.ndarray,
    returns: np.ndarray | None,
    spec: PretrainSpec,
    seed: int = 0,
) -> list[float]:
    """Fit ``policy``'s mean action to ``actions`` (and, with ``returns``, its value head) on
    ``obs`` (all ``(M, ...)``), ``spec.epochs`` passes; then set its log-std to
    ``spec.log_std``. Returns the mean action MSE of every epoch."""
    import torch

    rng = np.random.default_rng(seed)
    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    opt = torch.optim.Adam(params, lr=spec.learning_rate)
    dev = policy.device
    o_all = torch.as_tensor(obs, device=dev)
    a_all = torch.as_tensor(actions, device=dev)
    g_all = None if returns is None else torch.as_tensor(returns, device=dev)
    m = obs.shape[0]
    history = []
    policy.set_training_mode(True)
    for _ in range(spec.epochs):
        order = rng.permutation(m)
        total = 0.0
        for start in range(0, m, spec.batch_size):
            idx = torch.as_tensor(order[start : start + spec.batch_size], device=dev)
            mean, value = _mean_actions(policy, o_all[idx])
            loss_pi = ((mean - a_all[idx]) ** 2).mean()
            loss = loss_pi
            if g_all is not None:
                loss = loss + 0.5 * ((value - g_all[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss_pi.detach()) * len(idx)
        history.append(total / m)
    policy.set_training_mode(False)
    with torch.no_grad():
        policy.log_std.fill_(spec.log_std)
    return history


def _split(data: dict[str, np.ndarray], holdout: int):
    """(train, held out) arrays ``(M, ...)``: the last ``holdout`` sub-envs are held out."""
    n = data["obs"].shape[1]
    keep = slice(0, n - holdout)
    held = slice(n - holdout, n)

    def flat(x, s):
        x = x[:, s]
        return x.reshape(-1, *x.shape[2:])

    return {k: flat(v, keep) for k, v in data.items()}, {k: flat(v, held) for k, v in data.items()}


def _fit_set(data: dict[str, np.ndarray], spec: PretrainSpec, gamma: float, holdout: int):
    """Training arrays of one collected data set: observations, expert actions and (with
    ``spec.value``) returns where they are not cut short; NaN returns elsewhere."""
    g = discounted_returns(data["rewards"], data["dones"], gamma)
    g = np.where(_value_mask(data["dones"], gamma), g, np.nan).astype(np.float32)
    train, held = _split({**data, "returns": g}, holdout)
    return train, held


def pretrain(model, venv, spec: PretrainSpec, seed: int = 0) -> dict[str, Any]:
    """Warm-start ``model`` (SB3 PPO on ``venv``) by cloning the analytic expert (module
    docstring); returns the figures saved as ``pretrain.json``."""
    t0 = time.perf_counter()
    policy = model.policy
    gamma = float(getattr(model, "gamma", 0.99))
    expert = _expert(spec, venv)
    data = collect(venv, expert, spec.steps)
    train, held = _fit_set(data, spec, gamma, spec.holdout_envs)
    const = train["expert"].mean(axis=0)
    report: dict[str, Any] = {
        "spec": spec.as_dict(),
        "expert_transitions": int(data["obs"].shape[0] * data["obs"].shape[1]),
        "heldout_transitions": int(held["obs"].shape[0]),
        "heldout_mse_before": action_mse(policy, held["obs"], held["expert"]),
        "heldout_mse_constant": float(((held["expert"] - const) ** 2).mean())
        if held["obs"].shape[0]
        else math.nan,
        "rounds": [],
    }
    sets = [train]
    for rnd in range(spec.dagger_rounds + 1):
        obs = np.concatenate([s["obs"] for s in sets])
        act = np.concatenate([s["expert"] for s in sets])
        returns = None
        if spec.value:
            g = np.concatenate([s["returns"] for s in sets])
            ok = np.isfinite(g)
            g = np.where(ok, g, 0.0).astype(np.float32)
            # steps without a full return: fit the action only (value target = the prediction)
            returns = g if ok.all() else _masked_returns(policy, obs, g, ok)
        hist = behaviour_clone(policy, obs, act, returns, spec, seed + rnd)
        report["rounds"].append(
            {
                "round": rnd,
                "transitions": int(obs.shape[0]),
                "train_mse": hist,
                "heldout_mse": action_mse(policy, held["obs"], held["expert"]),
            }
        )
        if rnd == spec.dagger_rounds:
            break
        actor = _sampler(model)
        extra = collect(venv, expert, spec.dagger_steps, actor=actor)
        new, _ = _fit_set(extra, spec, gamma, 0)
        sets.append(new)
    report["heldout_mse_after"] = report["rounds"][-1]["heldout_mse"]
    report["wall_time_s"] = time.perf_counter() - t0
    return report


def _masked_returns(policy, obs: np.ndarray, g: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Return targets where known (``ok``), the value head's own prediction elsewhere (no
    gradient there)."""
    import torch

    with torch.no_grad():
        _, v = _mean_actions(policy, torch.as_tensor(obs, device=policy.device))
    return np.where(ok, g, v.cpu().numpy()).astype(np.float32)


def _sampler(model):
    """``obs -> actions`` sampled from ``model``'s policy (DAgger's learner rollouts)."""

    def act(obs):
        a, _ = model.predict(obs, deterministic=False)
        return a

    return act
