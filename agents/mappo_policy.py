"""The fleet trained by ``train.train_mappo`` (MAPPO, TorchRL), with the interface of
:class:`agents.AnalyticPolicy` and :class:`agents.RLlibPolicy`.

Roles (the layout :class:`FleetLayout` of a formation task, ``V`` agents, leader first):

* ``leader`` (``leader_0``): its motion components come from :class:`agents.AnalyticPolicy`
  (speed law ``env.leader_variant`` of the run's config); its **transmit gate** (and, with
  ``message_mode="learned"``, its **message**) come from the learned leader actor;
* ``follower`` (``follower_1 ... follower_{V-1}``): one actor shared by every follower (its
  observation holds its lane offsets) drives the motion components. With
  ``follower_transmit=False`` (the default of ``train.train_mappo``) the followers' gate and
  message components are not learned: they are sent as ``-1`` and ``0`` and the env ignores
  them anyway; with ``follower_transmit=True`` the follower actor drives its gate and message
  too. With ``env.follower_mode: residual`` (the run's config) the follower actor's output is a
  bounded **correction** to the analytic law's action from the same observation
  (:mod:`agents.residual`: ``clip(a_analytic + scale * a_learned, -1, 1)``, the settings
  ``env.residual`` as an SB3 residual kind's ``env.options.residual``); ``direct`` (the
  default): the actor's output is the action.

Both actors are TorchRL ``ProbabilisticActor``\\ s over a ``MultiAgentMLP`` (decentralised: each
agent sees only its own observation) with a ``TanhNormal`` in ``[-1, 1]``; acting here is
deterministic (the distribution's deterministic sample, ``ExplorationType.DETERMINISTIC``).

``policy = MAPPOPolicy.load(path, env)``: ``path`` is a ``train.train_mappo`` run folder
(``config.yaml`` with ``trainer: mappo``, ``policy.pt`` the last weights, ``best_policy.pt`` the
best on the validation seeds) or one of the two ``.pt`` files; a run folder loads
``best_policy.pt`` (``which="best"``, the default) or ``policy.pt`` (``which="last"``).
``env``: a ``formation_v0`` PettingZoo env (``{agent: obs}`` -> ``{agent: action}``, every agent
present) or a batched formation task / ``FormationVectorEnv`` (``(E, V, obs_dim)`` ->
``(E, V, act_dim)``, what ``baselines.benchmark`` and ``baselines.evaluation`` use). The env's
observation and action spaces must fit the checkpoint's (``ValueError`` otherwise).

Importing this module imports neither torch nor torchrl; :meth:`MAPPOPolicy.load` does
(``pip install -e ".[torchrl]"``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.learned_common import formation_env_mode
from agents.shipped import resolve_name
from auv_envs.core.validation import check_choice
from auv_envs.optional import EXTRAS, require
from auv_envs.yaml_io import safe_load

__all__ = [
    "FOLLOWER_MODES",
    "FleetLayout",
    "MAPPOPolicy",
    "build_actor",
    "compose_followers",
    "follower_residual",
    "zero_output_layer",
    "INSTALL",
    "is_mappo_run",
    "portable_state",
    "require_torchrl",
    "resolve_mappo_run",
]

GROUPS = ("leader", "follower")
LAST_FILE = "policy.pt"
BEST_FILE = "best_policy.pt"
ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU"}
#: what the follower actor's output is: the action (``direct``) or a correction to the
#: analytic law's (``residual``, :mod:`agents.residual`)
FOLLOWER_MODES = ("direct", "residual")


@dataclass(frozen=True)
class FleetLayout:
    """The per-agent sizes of a formation and which action components each role learns.

    ``n_motion``: motion components (the first ones of every action); ``leader_dim``: learned by
    the leader (gate, message); ``follower_dim``: learned by the followers (``n_motion``, or the
    whole action when their transmissions are obeyed)."""

    n_agents: int
    obs_dim: int
    act_dim: int
    n_motion: int
    leader_dim: int
    follower_dim: int

    @classmethod
    def of(cls, task, follower_transmit: bool) -> FleetLayout:
        """The layout of a formation ``task`` (or anything with ``.task``/``.inner``)."""
        inner = getattr(task, "task", task)
        inner = getattr(inner, "inner", inner)
        amap = inner.action_map
        if amap.gate_index is None:
            raise ValueError(
                "MAPPO learns the leader's transmit gate: the formation needs transmit_gate=True"
            )
        n_motion = int(amap.command_dim)
        act_dim = int(inner.act_dim)
        return cls(
            n_agents=int(inner.n_agents),
            obs_dim=int(inner.obs_dim),
            act_dim=act_dim,
            n_motion=n_motion,
            leader_dim=act_dim - n_motion,
            follower_dim=act_dim if follower_transmit else n_motion,
        )

    def group_size(self, group: str) -> int:
        return 1 if group == "leader" else self.n_agents - 1

    def group_dim(self, group: str) -> int:
        return self.leader_dim if group == "leader" else self.follower_dim

    def assemble(
        self, leader_motion: np.ndarray, leader: np.ndarray, follower: np.ndarray
    ) -> np.ndarray:
        """The fleet's actions ``(E, V, act_dim)`` float64 from the leader's analytic motion
        ``(E, n_motion)``, the leader actor's ``(E, 1, leader_dim)`` and the follower actor's
        ``(E, V-1, follower_dim)`` outputs; unlearned follower components: gate -1, message 0."""
        E = leader_motion.shape[0]
        out = np.zeros((E, self.n_agents, self.act_dim))
        out[:, 0, : self.n_motion] = leader_motion
        out[:, 0, self.n_motion :] = leader[:, 0]
        out[:, 1:, : self.follower_dim] = follower
        if self.follower_dim == self.n_motion:
            out[:, 1:, self.n_motion] = -1.0  # the gate (masked by the env in any case)
        return out


def follower_residual(env, config: dict[str, Any]):
    """The analytic part of the followers of ``env`` (a formation env or task) for a run's
    ``config``: an :class:`agents.residual.ResidualAnalytic` of agents ``1 ... V-1`` with the
    spec ``env.residual`` when ``env.follower_mode`` is ``residual``; None for ``direct``."""
    env_cfg = config.get("env") or {}
    mode = env_cfg.get("follower_mode", "direct")
    check_choice("env.follower_mode", mode, FOLLOWER_MODES)
    if mode == "direct":
        return None
    from agents.residual import ResidualAnalytic, ResidualSpec, _inner_task

    n_agents = int(_inner_task(env).n_agents)
    spec = ResidualSpec.from_mapping(env_cfg.get("residual"))
    return ResidualAnalytic(env, np.arange(1, n_agents), spec)


def compose_followers(residual, obs: np.ndarray, learned: np.ndarray) -> np.ndarray:
    """The followers' action components ``(E, V-1, follower_dim)`` for the fleet's observations
    ``obs (E, V, obs_dim)`` and the follower actor's outputs ``learned (E, V-1, follower_dim)``:
    ``learned`` itself without a ``residual`` part (``direct``), else
    :func:`agents.residual.compose` of the analytic law's first ``follower_dim`` components
    and ``learned``."""
    if residual is None:
        return learned
    from agents.residual import compose

    analytic = residual.act(np.asarray(obs, dtype=np.float64)[:, 1:])
    return compose(analytic[..., : learned.shape[-1]], learned, residual.spec.scale)


def zero_output_layer(actor, action: np.ndarray | None = None) -> None:
    """Zero the last linear layer (weights and biases) of a :func:`build_actor` actor: its
    Gaussian's scale is the ``init_scale`` for every observation and its location 0, so a
    residual follower's deterministic correction starts at exactly 0; with ``action``
    (``(group_dim,)`` in ``(-1, 1)``) the location biases are ``atanh(action)`` instead: the
    deterministic output is ``action`` for every observation (a leader's gate that starts
    by transmitting at every step: ``action[0] > 0``)."""
    import torch

    mlp = actor.module[0].module[0]  # ProbabilisticActor > TensorDictModule > Sequential
    layers = {}
    for name, p in mlp.named_parameters():  # "params.<layer>.weight" / ".bias"
        layers.setdefault(int(name.rsplit(".", 2)[-2]), []).append(p)
    with torch.no_grad():
        weight, bias = layers[max(layers)]
        weight.zero_()
        bias.zero_()
        if action is not None:
            loc = torch.atanh(torch.as_tensor(np.asarray(action, dtype=np.float32)))
            bias[..., : loc.shape[-1]] = loc  # NormalParamExtractor: location first, then scale


def _activation(name: str):
    import torch.nn as nn

    check_choice("algo.model.activation", name, tuple(ACTIVATIONS))
    return getattr(nn, ACTIVATIONS[name])


def build_actor(
    group: str,
    layout: FleetLayout,
    cells: list[int],
    activation: str = "tanh",
    init_scale: float = 1.0,
):
    """The TorchRL actor of ``group``: ``(group, "observation")`` -> ``(group, "action")`` and
    ``(group, "action_log_prob")``, one parameter set shared by the group's agents.
    ``init_scale``: the Gaussian's scale (before the tanh) for a zero network output (a biased
    softplus of the network's scale output)."""
    import torch.nn as nn
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torchrl.modules import MultiAgentMLP, ProbabilisticActor, TanhNormal

    net = nn.Sequential(
        MultiAgentMLP(
            n_agent_inputs=layout.obs_dim,
            n_agent_outputs=2 * layout.group_dim(group),
            n_agents=layout.group_size(group),
            centralized=False,
            share_params=True,
            num_cells=list(cells),
            activation_class=_activation(activation),
        ),
        NormalParamExtractor(scale_mapping=f"biased_softplus_{float(init_scale)!r}"),
    )
    module = TensorDictModule(
        net, in_keys=[(group, "observation")], out_keys=[(group, "loc"), (group, "scale")]
    )
    return ProbabilisticActor(
        module,
        in_keys=[(group, "loc"), (group, "scale")],
        out_keys=[(group, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
        log_prob_key=(group, "action_log_prob"),
    )


def resolve_mappo_run(path: str | Path, which: str = "best") -> tuple[Path, Path]:
    """``(weights file, config.yaml)`` of a ``train.train_mappo`` run folder (``which``:
    ``"best"`` or ``"last"``), of one of its ``.pt`` files or of a shipped MAPPO model's bare
    name (``agents/pretrained/NAME/``: its ``policy.pt`` holds the shipped actors, whichever
    ``which``); ``FileNotFoundError`` otherwise."""
    if which not in ("best", "last"):
        raise ValueError(f"which must be 'best' or 'last', got {which!r}")
    p = resolve_name(path)
    if p.is_file() and p.suffix == ".pt":
        weights = p
    else:
        weights = p / (BEST_FILE if which == "best" else LAST_FILE)
        if not weights.is_file() and which == "best" and (p / LAST_FILE).is_file():
            weights = p / LAST_FILE
    if not weights.is_file():
        raise FileNotFoundError(
            f"no MAPPO weights at {p} (expected a train.train_mappo run folder with "
            f"{BEST_FILE} or {LAST_FILE}, or one of those files)"
        )
    config = weights.parent / "config.yaml"
    if not config.is_file():
        raise FileNotFoundError(f"no config.yaml beside {weights}: the run's config is needed")
    return weights, config


def is_mappo_run(path: str | Path) -> bool:
    """Whether ``path`` is a ``train.train_mappo`` run folder or weights file, or a shipped
    MAPPO model's name."""
    try:
        _, config = resolve_mappo_run(path)
        data = safe_load(config.read_text()) or {}
    except (FileNotFoundError, yaml.YAMLError):
        return False
    return isinstance(data, dict) and data.get("trainer") == "mappo"


#: the non-tensor entries of a tensordict parameter tree's state dict that some tensordict
#: versions write (0.11) and others do not (0.15)
_TREE_META = ("__batch_size", "__device")


def portable_state(actor, saved: dict[str, Any]) -> dict[str, Any]:
    """``saved`` (an actor's state dict, written by any tensordict version) as ``actor``'s
    tensordict version loads it: the saved tensors, and the parameter trees' batch-size and
    device entries (not weights) of ``actor`` itself, whether ``saved`` has them or not."""

    def meta(key: str) -> bool:
        return key.rsplit(".", 1)[-1] in _TREE_META

    state = {k: v for k, v in saved.items() if not meta(k)}
    state.update({k: v for k, v in actor.state_dict().items() if meta(k)})
    return state


#: how to install what a MAPPO model needs
#: the install line of the ``torchrl`` extra (:data:`auv_envs.optional.EXTRAS`)
INSTALL = EXTRAS["torchrl"]


def require_torchrl(what: str = "this") -> None:
    """Import tensordict and torchrl (:func:`auv_envs.optional.require`): a missing one (or the
    torch they need) is a ``ModuleNotFoundError`` saying that ``what`` needs it and naming its
    extra, which the command lines turn into one ``error:`` line."""
    require("tensordict", what)
    require("torchrl", what)


class MAPPOPolicy:
    """The MAPPO fleet acting in a formation env or task (see the module docstring).

    Build with :meth:`load`, or from live ``actors`` (``{"leader": ..., "follower": ...}``,
    :func:`build_actor`) and the run's resolved ``config``."""

    def __init__(self, actors: dict[str, Any], env, config: dict[str, Any]):
        from agents.analytic_policy import AnalyticPolicy

        self.config = config
        self.actors = dict(actors)
        task, self._mode, self._names = formation_env_mode(env, "MAPPOPolicy")
        options = (config.get("env") or {}).get("options") or {}
        layout = FleetLayout.of(task, bool(options.get("follower_transmit", False)))
        saved = config.get("layout")
        if saved is not None and asdict(layout) != dict(saved):
            have = asdict(layout)
            diff = [k for k in have if have[k] != dict(saved).get(k)]
            raise ValueError(
                "observation/action space mismatch: the run was trained on the layout "
                f"{', '.join(f'{k}={dict(saved).get(k)}' for k in diff)}, this env has "
                f"{', '.join(f'{k}={have[k]}' for k in diff)} (fleet size, vehicle_model, "
                "message_mode or observation options differ)"
            )
        self.layout = layout
        variant = (config.get("env") or {}).get("leader_variant", "paper")
        self._analytic = AnalyticPolicy(env, variant=variant)
        #: the followers' analytic part (``env.follower_mode: residual``; None: ``direct``)
        self.residual = follower_residual(env, config)
        self.seed: int | None = None

    @classmethod
    def load(
        cls, path: str | Path, env, config: dict[str, Any] | None = None, which: str = "best"
    ) -> MAPPOPolicy:
        """Restore the actors of a run folder, weights file or shipped name for ``env``;
        ``ModuleNotFoundError`` naming the ``torchrl`` extra when torchrl is not installed."""
        weights, config_path = resolve_mappo_run(path, which)
        require_torchrl(f"the MAPPO model {path}")
        import torch

        if config is None:
            config = safe_load(config_path.read_text()) or {}
        if config.get("trainer") != "mappo":
            raise ValueError(f"{config_path} is not a train.train_mappo config (trainer: mappo)")
        state = torch.load(weights, map_location="cpu", weights_only=True)
        layout = FleetLayout(**config["layout"])
        model = (config.get("algo") or {}).get("model") or {}
        actors = {}
        for g in GROUPS:
            actor = build_actor(
                g,
                layout,
                model["actor_cells"],
                model["activation"],
                model.get("init_scale", 1.0),
            )
            actor.load_state_dict(portable_state(actor, state[g]))
            actor.eval()
            actors[g] = actor
        return cls(actors, env, config)

    @staticmethod
    def policy_options_of(path: str | Path) -> dict[str, Any]:
        """The env options the run's fleet flies with on any scenario (what
        ``baselines.benchmark`` adds to a scenario's): its observation options
        (:data:`auv_envs.tasks.options.OBSERVATION_OPTIONS`) and ``follower_transmit``."""
        from auv_envs.tasks.options import OBSERVATION_OPTIONS

        _, config = resolve_mappo_run(path)
        options = ((safe_load(config.read_text()) or {}).get("env") or {}).get("options") or {}
        out = {k: options[k] for k in OBSERVATION_OPTIONS if k in options}
        out["follower_transmit"] = bool(options.get("follower_transmit", False))
        return out

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (the actors are stateless; the analytic laws' states, the
        leader's and a residual follower part's, are cleared)."""
        self.seed = seed
        self._analytic.reset(seed)
        if self.residual is not None:
            self.residual.reset()

    def learned(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        """The actors' deterministic outputs for ``obs (E, V, obs_dim)``: ``{"leader":
        (E, 1, leader_dim), "follower": (E, V-1, follower_dim)}``, float64 in ``[-1, 1]`` (a
        residual follower's: its corrections, before :func:`compose_followers`)."""
        import torch
        from tensordict import TensorDict
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        x = torch.as_tensor(np.asarray(obs, dtype=np.float32))
        td = TensorDict(
            {"leader": {"observation": x[:, :1]}, "follower": {"observation": x[:, 1:]}},
            batch_size=[x.shape[0]],
        )
        out = {}
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for g in GROUPS:
                a = self.actors[g](td)[g, "action"]
                out[g] = np.clip(a.numpy().astype(np.float64), -1.0, 1.0)
        return out

    def _act_batch(self, obs: np.ndarray, motion: np.ndarray) -> np.ndarray:
        V = self.layout.n_agents
        if obs.ndim != 3 or obs.shape[1] != V:
            raise ValueError(f"observations must be (num_envs, {V}, obs_dim), got {obs.shape}")
        out = self.learned(obs)
        follower = compose_followers(self.residual, obs, out["follower"])
        return self.layout.assemble(motion, out["leader"], follower)

    def act(self, observations):
        """Actions for ``observations`` (dict or batch, see the module docstring)."""
        if self._mode == "batch":
            obs = np.asarray(observations, dtype=np.float64)
            motion = self._analytic.act(obs)[:, 0, : self.layout.n_motion]
            return self._act_batch(obs, motion)
        if not isinstance(observations, dict):
            raise TypeError("observations must be a dict {agent: obs} for a PettingZoo env")
        if set(observations) != set(self._names):
            raise ValueError(
                f"MAPPOPolicy acts for the whole fleet {list(self._names)}, got "
                f"{sorted(observations)}"
            )
        motion = self._analytic.act(observations)[self._names[0]][: self.layout.n_motion]
        obs = np.stack([np.asarray(observations[n], dtype=np.float64) for n in self._names])
        acts = self._act_batch(obs[None], np.asarray(motion)[None])[0]
        return {n: acts[i] for i, n in enumerate(self._names)}
