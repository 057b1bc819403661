"""One policy, named as the benchmark names it, flown episode by episode on a rendering env: the
common part of :mod:`baselines.record_episode` (an animation) and :mod:`baselines.enjoy` (a
viewer, as rl-zoo3's ``enjoy``).

``NAME_OR_RUN`` is one of

* a hand-designed policy of the benchmark (:data:`baseline_names`): ``analytic_paper``,
  ``analytic_feedforward``, their ``_current_aware`` path followers, ``ilos``, ``lapierre``
  (the rudder-steered vehicle), ``analytic_event`` (formation) and the tuned ones
  (``analytic_tuned``, ``ilos_tuned``, ``analytic_event_tuned``);
* a shipped model's name (``agents.trained.pretrained_names()``: ``ppo_pipeline``, ...);
* a training run folder of ``train.train_sb3`` or ``train.train_rllib`` (RLlib needs ray).

The policy is built by the benchmark's own factory (:func:`baselines.benchmark.policy_specs`),
so it is the policy the benchmark flies, on the env kind it flies there: a trained model on
the env kind of its training (``pipeline`` or the ``formation``), with its observation options;
``lapierre`` on the underactuated (dynamic, rudder-steered) vehicle; the others on either env
(``--env``, default the formation). The episode is the env's defaults otherwise (``--seconds``
long, ``--vehicle-model`` if given).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ENVS",
    "EpisodeStats",
    "baseline_names",
    "env_kind_of",
    "fly_episode",
    "make_env",
    "resolve_policy",
]

#: the env kinds a policy can be flown on
ENVS = ("pipeline", "formation")
#: the benchmark config that lists every hand-designed policy (no trained run)
_BASELINES = {
    "variants": ["paper", "feedforward"],
    "current_aware_variants": ["paper", "feedforward"],
    "baselines": True,
    "tuned": True,
    "runs": [],
    "device": "cpu",
}


def _baseline_specs() -> dict[str, Any]:
    from baselines.benchmark import policy_specs

    return {s.name: s for s in policy_specs(dict(_BASELINES))}


def baseline_names() -> list[str]:
    """The hand-designed policies by their benchmark names."""
    return list(_baseline_specs())


def resolve_policy(name_or_run: str, device: str = "cpu"):
    """The benchmark's :class:`~baselines.benchmark.PolicySpec` of ``name_or_run`` (module
    docstring); ``ValueError`` listing the accepted names when it is none of them."""
    from agents.trained import pretrained_names
    from baselines.benchmark import policy_specs

    if not str(name_or_run).strip():
        raise ValueError("--policy must name a policy, a shipped model or a run folder, got ''")
    specs = _baseline_specs()
    if name_or_run in specs:
        return specs[name_or_run]
    shipped = pretrained_names()
    if not (Path(name_or_run).exists() or name_or_run in shipped):
        raise ValueError(
            f"--policy {name_or_run!r} is not a policy name, a shipped model or a run folder; "
            f"policies: {', '.join(specs)}; shipped models: {', '.join(shipped) or 'none'}"
        )
    cfg = {**_BASELINES, "variants": [], "current_aware_variants": [], "baselines": False}
    cfg.update(tuned=False, runs=[str(name_or_run)], device=device)
    (spec,) = [s for s in policy_specs(cfg) if s.trained]
    return spec


def env_kind_of(spec, requested: str | None) -> str:
    """The env kind to fly ``spec`` on: its own (a trained model's), else ``requested``, else
    the formation; ``ValueError`` when ``requested`` is not the one it flies."""
    if requested is not None and requested not in ENVS:
        raise ValueError(f"--env must be one of {list(ENVS)}, got {requested!r}")
    if spec.env is not None and requested not in (None, spec.env):
        raise ValueError(f"--policy {spec.name} flies the {spec.env} env, not --env {requested}")
    return spec.env or requested or "formation"


def make_env(
    kind: str,
    spec,
    render_mode: str | None,
    seconds: float,
    vehicle_model: str | None = None,
):
    """The env of ``kind`` for ``spec``: the Gymnasium ``PipelineFollowing-v0`` or
    ``formation_v0.parallel_env``, ``seconds`` long, with the policy's observation options and
    actuation (``lapierre``: the underactuated dynamic vehicle)."""
    options: dict[str, Any] = {**spec.options, "episode_length_s": float(seconds)}
    if spec.actuation is not None:
        options["actuation"] = spec.actuation
        if spec.actuation == "underactuated" and vehicle_model is None:
            vehicle_model = "dynamic"
    if vehicle_model is not None:
        options["vehicle_model"] = vehicle_model
    if kind == "pipeline":
        import gymnasium as gym

        import auv_envs  # noqa: F401  (registers the ids)

        return gym.make("auv_envs/PipelineFollowing-v0", render_mode=render_mode, **options)
    from auv_envs import formation_v0

    return formation_v0.parallel_env(render_mode=render_mode, **options)


EpisodeStats = dict[str, float]


def fly_episode(
    env, policy, seed: int, on_step: Callable[[int, bool], None] | None = None
) -> EpisodeStats:
    """One episode of ``policy`` on ``env`` (a Gymnasium or a PettingZoo parallel env) from
    ``seed``; ``on_step(k, done)`` after every step ``k = 1, 2, ...`` (and ``on_step(0, False)``
    after the reset). Returns ``steps``, ``return`` (the sum of the rewards; the mean over the
    agents for the formation), ``mean_abs_y_e_m`` (cross-track error, mean over steps and
    vehicles) and, for the formation, ``mean_abs_delta_s_m`` (the followers' formation error)."""
    multi = hasattr(env, "possible_agents")
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    if on_step is not None:
        on_step(0, False)
    total, y_e, ds, k = 0.0, [], [], 0
    while True:
        if multi:
            obs, rew, _, _, infos = env.step(policy.act(obs))
            total += float(np.mean(list(rew.values())))
            y_e += [abs(float(i["cross_track_error"])) for i in infos.values()]
            ds += [abs(float(i["formation_error"])) for a, i in infos.items() if a != "leader_0"]
            done = not env.agents
        else:
            obs, r, term, trunc, info = env.step(policy.act(obs))
            total += float(r)
            y_e.append(abs(float(info["cross_track_error"])))
            done = bool(term or trunc)
        k += 1
        if on_step is not None:
            on_step(k, done)
        if done:
            break
    out = {"steps": float(k), "return": total, "mean_abs_y_e_m": float(np.mean(y_e))}
    if multi:
        out["mean_abs_delta_s_m"] = float(np.mean(ds)) if ds else float("nan")
    return out
