"""``formation_v0``: a leader and its followers inspect a pipeline in formation (PettingZoo).

## Description

The paper's scenario (Xiang et al., "Coordinated formation control of multiple AUVs for
pipeline inspection", Section 5): three AUVs fly a triangle over a curved pipeline, the leader
(``leader_0``, ``possible_agents[0]``) 5 m above it, the followers ``follower_1`` (d = -7 m, to
the right) and ``follower_2`` (d = +7 m, left) l0 = 5 m behind. Each follows its own lane (the
pipeline offset by d) with a virtual target; the followers coordinate their progress with the
leader from what they hear over an acoustic channel: by default the leader broadcasts its
along-path length s_1 every step (32-bit float32, range delay at 1500 m/s, budget 400 bit/s per
agent). Logic: :class:`auv_envs.tasks.FormationTask` (this class is only the adapter).

## Action Space

Per agent ``Box(-1, 1, (n,), float32)``: motion components (kinematic ``[speed, yaw_rate]``
onto ``[0, 2.5] m/s x [-15, 15] deg/s``; dynamic ``[tau_u, tau_v, tau_r]``), then the transmit
gate (``transmit_gate=True``, the default: the agent broadcasts this step when > 0; with
``transmit_gate=False`` there is no gate, the leader always broadcasts and the followers
never; ``follower_transmit=False`` ignores the followers' gates: they send only after
taking the lead), then the message values in [-1, 1] (``message_mode="learned"`` only:
``message_size`` of them). Other message modes (s_1 with its rate, a timestamp or the next
stop: :mod:`auv_envs.core.messages`) add no action, only their values to the observation.
``broadcast_period_s`` thins the allowed transmissions (1.0: once a second, the "1 Hz
broadcast"). Out-of-range actions are clipped; NaN/inf, wrong shapes, unknown or missing
agents raise ``ValueError``.

## Observation Space

Per agent ``Box(low, high, (29,), float64)`` at the defaults (:mod:`auv_envs.tasks.observations`;
``obs_dtype="float32"``: float32, the global state too):

| idx | name | scale | idx | name | scale |
|-----|------|-------|-----|------|-------|
| 0, 1 | s_e, y_e (m) | 16 m | 15 | target speed s' | 2 m/s |
| 2, 3 | sin, cos psi_e | 1 | 16 | progress s / L | 1 |
| 4 | psi_e (rad) | 4 rad | 17 | s (m) | arc_scale_m (512 m) |
| 5 | depth error (m) | 4 m | 18, 19 | sin, cos psi_B | 1 |
| 6, 7 | u, v (m/s) | 2 m/s | 20 | depth (m) | 16 m |
| 8 | r (rad/s) | 0.25 rad/s | 21, 24 | msg from other agent k | arc_scale_m |
| 9 | v_t - v_1^d | 2 m/s | 22, 25 | age of msg k (since reception) | 4 s |
| 10 | curvature at target | 1/16 1/m | 23, 26 | never received from k | 1 |
| 11-14 | curvature 5, 10, 20, 40 m ahead | 1/16 1/m | 27, 28 | lane d, l0 (m) | lane_scale_m |

The other agents k are listed in ``possible_agents`` order, skipping the observer. With
``observed_senders="leader"`` the shared part holds the leader's block only (msg, age, never),
then the lane: ``(26,)`` at the defaults, the same for any number of followers; with
``observed_senders="lead"`` the block of the vehicle the agent coordinates with by the takeover
rule, its index, the lane relative to it, a flag for leading itself, then the lane: ``(30,)``
for any number of followers (:mod:`auv_envs.tasks.observations`).

## Rewards

Per agent ``r = sum_k w_k term_k`` (:mod:`auv_envs.tasks.rewards`): cross_track, along_track,
heading, depth, speed, control_effort, progress, failure (-1 on the step the agent's vehicle is
lost, grounded or collides; weight 100), formation ``-|Delta s|``, slot ``-distance to
the formation slot`` (followers), bits ``-bits_sent / (budget dt)``, separation (0 beyond
``near_miss_distance_m`` = 5 m from the nearest vehicle, -1 at ``collision_distance_m`` = 2 m;
the closest approach within the step).
``infos[agent]`` is flat (one number per key, NumPy scalars), with the same keys for every agent at
every step (see ``docs/torchrl.md``): ``cross_track_error``, ``along_track_error``,
``heading_error``, ``depth_error``, ``speed``, ``distance_to_target``, ``bits_sent``, ``altitude_m``
(the least height above the seabed during the step), ``min_separation_m`` (the least 3-D distance to
any other vehicle during the step; both swept over the step, not only at its end:
:mod:`auv_envs.tasks.swept`) (float64, SI), ``formation_error`` (Delta s, m) and ``slot_distance``
(m) (0 for the leading vehicle), the flags ``lost``, ``grounded``, ``collision``, ``is_leader``,
``failed`` (``np.bool_``), ``leader_agent`` (int64: the index in ``possible_agents`` of the agent
currently leading, its name ``env.possible_agents[info["leader_agent"]]``; 0 (``leader_0``) until a
leader failure is noticed, see ``leader_failure_time``), ``reward_term_<name>`` (the unweighted
reward terms above, e.g. ``reward_term_cross_track``) and the episode's inspection coverage
``coverage_at_least_1``, ``coverage_at_least_2``, ``coverage_all``, ``coverage_longest_gap_m``,
``coverage_inspected_m`` (0 but on the step that ends the episode). The step's reward is not
repeated in the infos.

## Starting State

The paper's: positions (30, -30, 5), (20, -30, 0), (40, -30, 0) m, heading east, 0.1 m/s (no
randomness: seeds matter only with ``start`` noise, a random current or a lossy channel). With
other pipelines or fleets: the formation slots at 20 m along the pipeline.

## Episode End

For every agent at once: terminated when a vehicle is lost (farther than ``lost_distance_m`` =
50 m from its virtual target), grounded (at the seabed at any time within the step;
``terminate_on_grounding=True``), in a collision (closer than ``collision_distance_m`` to
another vehicle at any time within the step; ``terminate_on_collision=True``) or
the leader's target reaches the end of the pipeline; truncated after ``episode_length_s``
(300 s = 3000 steps of 0.1 s) or ``max_cycles`` steps (the MPE convention). Then ``agents`` is
empty.

## Arguments

``formation_v0.parallel_env(pipeline="paper", n_followers=2, lateral_offsets_m=(0, -7, 7),
altitudes_m=5.0, along_track_offsets_m=(0, 5, 5), vehicle_model="kinematic", dt_s=0.1,
episode_length_s=300.0, channel={...}, message_mode="arc_length", transmit_gate=True,
broadcast_period_s=None, current={...}, reward_weights={...}, render_mode=None, ...)``: see
:mod:`auv_envs.tasks.options`. ``state()`` returns the global state (``state_space``).
``inspection_stops={...}`` / ``speed_schedule=...`` give the leader a mission speed profile
drawn per episode (mission data its reference policy flies and the followers do not know;
:mod:`auv_envs.core.mission`); the observation spaces do not change.

## Version History

* v0: initial version.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv

from auv_envs.envs._common import (
    RenderMixin,
    check_obs_dtype,
    check_render_mode,
    check_seed,
    draw_seed,
    infos_per_agent,
    obs_box,
)
from auv_envs.tasks.actions import as_float_array
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.options import FormationOptions

__all__ = ["FormationParallelEnv"]


class FormationParallelEnv(RenderMixin, ParallelEnv):
    """PettingZoo ParallelEnv of :class:`~auv_envs.tasks.FormationTask` (see module docstring)."""

    metadata = {
        "render_modes": ["human", "rgb_array"],
        "name": "formation_v0",
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(self, render_mode: str | None = None, options=None, obs_dtype="float64", **kwargs):
        if options is None:
            options = FormationOptions.from_kwargs(**kwargs)
        elif kwargs:
            raise TypeError(
                f"pass either options= or keyword arguments, not both: {sorted(kwargs)}"
            )
        self.render_mode = check_render_mode(render_mode)
        self.obs_dtype = check_obs_dtype(obs_dtype)
        self._cast = self.obs_dtype != np.float64
        self.options = options
        self.task = FormationTask(options, num_envs=1)
        self.task.reward_term_infos = False  # the per-agent infos read task.last_terms
        self.task_agent_names = self.task.agent_names
        self.possible_agents = list(self.task.agent_names)
        self.agents: list[str] = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        dtype = self.obs_dtype
        low, high = self.task.obs_low, self.task.obs_high
        obs_space = obs_box(low, high, dtype)
        self._obs_spaces = {
            a: obs_space if i == 0 else obs_box(low, high, dtype)
            for i, a in enumerate(self.possible_agents)
        }
        self._act_spaces = {
            a: spaces.Box(-1.0, 1.0, shape=(self.task.act_dim,), dtype=np.float32)
            for a in self.possible_agents
        }
        self.state_space = obs_box(self.task.state_low, self.task.state_high, dtype)
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / options.sim.dt_s)))
        self._np_random, _ = seeding.np_random()
        self._actions = np.zeros((1, len(self.possible_agents), self.task.act_dim))
        self._act_shape = (self.task.act_dim,)
        self._all = tuple(range(len(self.possible_agents)))

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Box:
        try:
            return self._obs_spaces[agent]
        except KeyError:
            raise ValueError(f"unknown agent {agent!r}; possible: {self.possible_agents}") from None

    def action_space(self, agent: str) -> spaces.Box:
        try:
            return self._act_spaces[agent]
        except KeyError:
            raise ValueError(f"unknown agent {agent!r}; possible: {self.possible_agents}") from None

    # ------------------------------------------------------------------ api
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Reset; ``seed`` goes to the simulator's stream, ``None`` draws the next seed from the
        env's generator (deterministic after a seeded reset). ``options`` is unused."""
        if seed is not None:
            seed = check_seed(seed)
            self._np_random, _ = seeding.np_random(seed)
        task_seed = seed if seed is not None else draw_seed(self._np_random)
        obs, infos = self.task.reset(seeds=np.array([task_seed]))
        self.agents = list(self.possible_agents)
        self._render_reset()
        if self.render_mode == "human":
            self.render()
        obs = self._obs(obs)
        return dict(zip(self.possible_agents, obs[0], strict=False)), self._agent_infos(infos)

    def step(self, actions: dict):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode (no live agents): call reset()")
        if not isinstance(actions, dict):
            raise TypeError(
                f"actions must be a dict {{agent: action}}, got {type(actions).__name__}"
            )
        if len(actions) != len(self.agents) or actions.keys() != self._index.keys():
            unknown = sorted(set(actions) - set(self._index))
            missing = sorted(set(self.agents) - set(actions))
            raise ValueError(
                f"actions must hold one entry per live agent {self.agents}; "
                f"unknown: {unknown}, missing: {missing}"
            )
        buf = self._actions
        shape = self._act_shape
        for i, a in enumerate(self._index):
            act = actions[a]
            # the common case (a float array of the right shape) is cast into the buffer as
            # as_float_array would; anything else takes the full check
            if type(act) is not np.ndarray or act.dtype.kind != "f" or act.shape != shape:
                act = as_float_array(act, f"action of {a!r}")
                if act.shape != shape:
                    raise ValueError(f"action of {a!r} must have shape {shape}, got {act.shape}")
            buf[0, i] = act
        obs, rewards, terminated, truncated, infos = self.task.step(buf)
        names = self.possible_agents
        obs = self._obs(obs)
        term, trunc = bool(terminated[0]), bool(truncated[0])
        out = (
            dict(zip(names, obs[0], strict=False)),  # (one row per agent: stops at the names)
            dict(zip(names, rewards[0].tolist(), strict=True)),
            dict.fromkeys(names, term),
            dict.fromkeys(names, trunc),
            self._agent_infos(infos),
        )
        if term or trunc:
            self.agents = []
        self._render_track()
        return out

    def _agent_infos(self, infos: dict) -> dict:
        # leader_agent: the leader's index in possible_agents (the same scalar for every agent)
        task = self.task
        leader = {"leader_agent": np.int64(task.leader[0])}
        names = self.possible_agents
        return infos_per_agent(infos, task.term_names, task.last_terms, names, self._all,
                               extra=leader, block=task.last_info_block)  # fmt: skip

    def state(self) -> np.ndarray:
        """Global state (all vehicles' states and errors), see ``BaseTask.state``."""
        return self._obs(self.task.state()[0])

    def _obs(self, x: np.ndarray) -> np.ndarray:
        """``x`` in the env's ``obs_dtype`` (``x`` itself for float64)."""
        return x.astype(self.obs_dtype) if self._cast else x
