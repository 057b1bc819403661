"""Flat, normalised observations, batched ``(num_envs, n_agents, obs_dim)`` float64.

Each component is ``physical / scale``, clipped to ``[-bound, bound]`` (``[low, high]`` below),
which are exactly the observation ``Box``'s bounds. Scales marked *exact* are powers of two, and
their bounds lie beyond the component's physical range during an episode, so ``physical =
obs * scale`` recovers the simulator's float64 value bit for bit: a policy can rebuild its
controller inputs from the observation alone (``agents.AnalyticPolicy`` does).

Own part (every agent; ``L`` = ``arc_scale_m``, the smallest power of two >= the longest path,
512 m for the paper's pipeline; ``B = 2 lost_distance_m / 16``):

===  ========================  ===================================  ==========  ==========  =====
idx  name                      physical quantity (SI)               scale       bound       exact
===  ========================  ===================================  ==========  ==========  =====
0    ``s_e``                   along-track error to the target (m)  16 m        +-B         yes
1    ``y_e``                   cross-track error, + left (m)        16 m        +-B         yes
2    ``sin_psi_e``             sin of the course error              1           +-1
3    ``cos_psi_e``             cos of the course error              1           +-1
4    ``psi_e``                 course error psi_W - psi_F (rad)     4 rad       +-1         yes
5    ``depth_error``           z - z_ref, + too deep (m)            4 m         +-8
6    ``u``                     surge speed through the water (m/s)  2 m/s       +-4         yes
7    ``v``                     sway speed (m/s)                     2 m/s       +-4         yes
8    ``r``                     yaw rate (rad/s)                     0.25 rad/s  +-8         yes
9    ``speed_error``           v_t - v_1^d (m/s)                    2 m/s       +-4
10   ``curvature``             c_c at the virtual target (1/m)      1/16 1/m    +-16        yes
11+  ``curvature_ahead_<d>m``  c_c at s + d, d in preview (1/m)     1/16 1/m    +-16
.    ``target_speed``          virtual-target speed s' (m/s)        2 m/s       +-8
.    ``progress``              s / (length of the own path)         1           +-1
.    ``s``                     own virtual-target arc length (m)    L           +-1         yes
.    ``sin_psi``, ``cos_psi``  heading psi_B                        1           +-1
.    ``depth``                 depth z, + down (m)                  16 m        +-8
===  ========================  ===================================  ==========  ==========  =====

Shared part (formation only), appended in this order:

* for every *other* agent ``j`` (in ``possible_agents`` order, skipping itself), three values:
  ``msg_<j>``: the latest value received from ``j``, as in the message (``"arc_length"`` mode:
  its generalised along-path length / ``L``; ``"learned"`` mode: the value in [-1, 1]), exact,
  bound +-1, 0 if never received; ``age_<j>``: the age of that value (s) / 4 s, bound
  [0, 16] (exact below 64 s); if nothing was received yet, the time since the episode began
  (the age of what the receiver knows: nothing since the start); ``never_<j>``: 1 if nothing
  was ever received from ``j`` since the reset, else 0;
* ``lane_d``, ``lane_l0``: the agent's own lateral offset d (m, + left) and along-track offset
  l0 (m, + behind) / ``lane_scale_m`` (smallest power of two >= the largest |offset|, 8 m at the
  defaults), bound +-1, exact: constants of the mission so that a follower can compute
  Delta s = g_n(s_1 - l0) - s with ``s`` of the own part.

A message of several values (``message_mode`` ``"arc_length_rate"``, ``"next_stop"``, or
``"learned"`` with ``message_size=k > 1``: :mod:`auv_envs.core.messages`) adds its further
values after the lane, per observed sender (slot ``k`` as above) and field, in packet order:
``msg_<k>_<field>`` = the decoded value / scale, clipped to the bound, 0 if never received
(:meth:`ObservationLayout.extra_slot` gives the index); ``msg_<k>`` keeps the first value.

==================  =====================================  ==============  ========  =====
name                physical quantity (SI)                 scale           bound     exact
==================  =====================================  ==============  ========  =====
``msg_k_s_1_rate``  received ds_1/dt (m/s)                 2 m/s           +-2       yes
``msg_k_next_stop`` received next planned stop (m)         ``L``           +-1       yes
``msg_k_m<i>``      learned value i (i >= 1)               1               +-1       yes
==================  =====================================  ==============  ========  =====

The observation then has ``K (M - 1)`` more components (``M`` values per message, ``K``
observed senders: ``V - 1``, or 1 with ``observed_senders="leader"`` or ``"lead"``, where the
further values are named ``msg_lead_<field>``): 31 instead of 29 for the
paper's triangle with the rate; 33 with a learned message of 3 values.
``"arc_length_timestamp"`` adds none: its send time makes ``age_<j>`` the true age.

With the option ``observed_senders="leader"`` (default ``"all"``: the blocks above) the shared
part holds one block only, the leader's (vehicle 0): ``msg_0``, ``age_0``, ``never_0``, then
``lane_d``, ``lane_l0``, five components whatever the fleet's size, so that one follower policy
flies fleets of any size. The leader's own row holds what it received from itself: nothing
(``msg_0`` 0, ``age_0`` the time since the start, ``never_0`` 1). The lane scale is then at
least :data:`LEADER_LANE_SCALE_M` (32 m, the outer lanes of six followers at the default 7 m
spacing are at +-21 m), so that ``lane_d`` and ``lane_l0`` mean the same in a fleet of 2, 4 or
6 followers. The followers hear nothing from one another: after a leader failure none can
coordinate with the follower that takes the lead, and each then keeps its own slot pace.

With ``observed_senders="lead"`` the shared part holds the block of the vehicle ``L`` that the
agent coordinates with, chosen by the takeover rule from what *this* agent has received (the
rule of the analytic followers, :mod:`auv_envs.control.analytic`): ``L`` is the lowest-numbered
vehicle ``k`` below the agent whose observed age ``age_k`` (as in the default layout, clipped at
64 s; the time since the start if never heard) is below ``leader_timeout_s``, a follower never
heard from counting as alive (it transmits only once it leads); when no such vehicle exists,
the agent leads itself (``L`` = itself; always for the leader). Nine components whatever the
fleet's size (the lane scale at least :data:`LEADER_LANE_SCALE_M`, as with ``"leader"``):

==================  ============================================  ==========  ========  =====
name                value                                         scale       bound     exact
==================  ============================================  ==========  ========  =====
``msg_lead``        the latest value received from ``L``          as msg_j    +-1       yes
``age_lead``        its age (s), as ``age_j``                     4 s         [0, 16]
``never_lead``      1 if nothing was received from ``L``          1           [0, 1]    yes
``lead_self``       1 if the agent leads itself (``L`` = itself)  1           [0, 1]    yes
``lead_index``      ``L``                                         8 (*)       [0, 1]    yes
``lead_d``          ``d - d_L``: the own lane beside L's (m)      lane scale  +-2       yes
``lead_l0``         ``l0 - l0_L``: the own lane behind L's (m)    lane scale  +-2       yes
``lane_d``          the own lateral offset d (m)                  lane scale  +-1       yes
``lane_l0``         the own along-track offset l0 (m)             lane scale  +-1       yes
==================  ============================================  ==========  ========  =====

(*) :data:`LEAD_INDEX_SCALE`, or the smallest power of two >= the number of vehicles above 8.
An agent that leads itself holds an empty block (``msg_lead`` 0, ``age_lead`` the time since
the start, ``never_lead`` 1, ``lead_d`` = ``lead_l0`` = 0); a message's further values are
those received from ``L`` (0 when it leads itself). ``Delta s = g_n(sigma_L - (l0 - l0_L)) -
s`` with ``sigma_L`` the received value dead-reckoned over its age: before a leader failure
``L`` is the leader and the block is ``"leader"``'s; after it (once the leader has been missing
for ``leader_timeout_s``) follower 1 leads itself and every other follower holds follower 1's
block, so that one follower policy flies fleets of any size through a leader failure.
:meth:`ObservationLayout.lead_of` reads ``L`` back from an observation.

Fine error features (only with the option ``fine_error_scale_m=f``), appended last, after the
shared part, so that every other index is unchanged:

=====  ==================  =====================================================  ======  =====
idx    name                value                                                  bound   exact
=====  ==================  =====================================================  ======  =====
-3     ``s_e_fine``        ``tanh(s_e / f)``                                      +-1     no
-2     ``y_e_fine``        ``tanh(y_e / f)``                                      +-1     no
-1     ``psi_e_fine``      ``tanh(psi_e / (f / 5 m))``: the course error that     +-1     no
                           closes a lateral error of f over 5 m of travel
=====  ==================  =====================================================  ======  =====

In a formation (the shared part present, ``message_mode="arc_length"``) two more follow:

=====  ==================  =====================================================  ======  =====
-2     ``lead_gap``        ``clip(g / 16 m)``                                     +-1     no
-1     ``lead_gap_fine``   ``tanh(g / f)``                                        +-1     no
=====  ==================  =====================================================  ======  =====

with ``g = sigma_1,rx + v_1^d age - l0 - sigma``: the leader's generalised along-path length as
last received from the leader (vehicle 0), dead-reckoned over the age of the message as the
followers' controller does (with the received rate or next stop where the message carries
them: :func:`auv_envs.core.messages.predicted_s1`), minus the agent's own along-track offset
and own generalised along-path length. With ``observed_senders="lead"`` the message is the one
of the vehicle ``L`` the agent coordinates with, ``g = sigma_L,rx + v_1^d age - (l0 - l0_L) -
sigma``, and 0 when the agent leads itself. ``Delta s = g (1 - d c_c)`` to first order: the
follower's coordination error as it can know it, resolved to the centimetre (``msg_0 / L``
resolves 1e-4 of L = 512 m). 0 for the leader itself, before the first reception, and in
``"learned"`` message mode.

They are the own errors of the first rows, saturating at a few ``f``: a 5 cm error is
``tanh(0.1) = 0.0997`` at f = 0.5 m, where ``y_e / 16 m`` gives 0.003, too fine a difference for
a small network's first layer to resolve. The policy thus sees both scales.

The age is what the receiver can know. Without timestamps (the default) a message says nothing
about when it left, so ``age_<j>`` is the time since its *reception* ``t - last_rx_time_s``; with
a timestamped channel (``ChannelConfig(timestamped=True)``: every message carries its sending
time, in bits charged to the budget) it is the true age since *sending* ``t - last_tx_time_s``,
which includes the airtime and the range delay.

``v_t`` (signed total speed) is not listed: it is ``sign(u) hypot(u, v)`` of the exact u, v.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from auv_envs.core import state as st
from auv_envs.core.frenet import wrap_angle  # noqa: F401  (re-exported for policies)
from auv_envs.core.message_age import AGE_BOUND, AGE_SCALE
from auv_envs.core.messages import obs_scale, predicted_s1
from auv_envs.core.simulator import Simulator, observables_of
from auv_envs.tasks import kernels as tk

__all__ = [
    "LEADER_LANE_SCALE_M",
    "LEAD_BLOCK",
    "LEAD_INDEX_SCALE",
    "OBSERVED_SENDERS",
    "ObservationLayout",
    "PathSampler",
    "power_of_two_at_least",
]

ERR_SCALE = 16.0
PSI_SCALE = 4.0
DEPTH_ERR_SCALE = 4.0
SPEED_SCALE = 2.0
YAW_RATE_SCALE = 0.25
CURV_SCALE = 1.0 / 16.0
DEPTH_SCALE = 16.0
FINE_COURSE_DISTANCE_M = 5.0  # psi_e_fine = tanh(psi_e / (f / this))
#: whose message blocks the shared part holds: every other vehicle's, the leader's only, or
#: the one of the vehicle each receiver coordinates with (the takeover rule)
OBSERVED_SENDERS = ("all", "leader", "lead")
#: the smallest lane scale (m) with ``observed_senders="leader"`` or ``"lead"`` (a power of two)
LEADER_LANE_SCALE_M = 32.0
#: the smallest scale of ``lead_index`` with ``observed_senders="lead"`` (a power of two)
LEAD_INDEX_SCALE = 8.0
#: the shared part's components with ``observed_senders="lead"``, in order
LEAD_BLOCK = ("msg_lead", "age_lead", "never_lead", "lead_self", "lead_index", "lead_d",
              "lead_l0", "lane_d", "lane_l0")  # fmt: skip
#: the bound of ``lead_d`` and ``lead_l0`` (differences of two lanes, each within +-1)
LEAD_RELATIVE_BOUND = 2.0


class PathSampler:
    """Cheap linear look-up of ``(x, y, z, psi, c_c)`` in a ``PathBank`` (one gather per call).

    ``psi`` and ``c_c`` equal ``PathBank.lookup`` (both are linear in the table there); x, y are
    linear instead of cubic Hermite (error below ``ds^2 c / 8``, 1e-5 m at ds = 5 cm), and so is
    z (error below ``ds^2 max|z''| / 8``, 2e-6 m over the rolling seabed): enough for previews,
    rewards and formation slots, never used for the dynamics, the depth reference or grounding.
    Beyond the ends the path continues straight with zero curvature, as in ``lookup``. Reads the
    bank's sampled tables (``PathBank._x`` ...).
    """

    def __init__(self, bank):
        self.table = np.stack([bank._x, bank._y, bank._z, bank._psi, bank._c], axis=-1)
        self.lengths, self.ds, self.kmax = bank.lengths, bank.ds, bank.kmax
        self.n_samples = bank.n_samples

    def at(self, path_index: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``(..., 5)`` = x, y, z, psi, c_c at arc lengths ``s`` of paths ``path_index``."""
        if tk.HAVE_NUMBA:
            path_index, s = np.broadcast_arrays(np.asarray(path_index, np.intp), s)
            out = np.empty(s.shape + (5,))
            tk.sample_linear(
                self.table, self.lengths, self.ds, self.n_samples, self.kmax,
                np.ascontiguousarray(path_index).reshape(-1),
                np.ascontiguousarray(s, dtype=float).reshape(-1), out.reshape(-1, 5),
            )  # fmt: skip
            return out
        length = self.lengths[path_index]
        sc = np.minimum(np.maximum(s, 0.0), length)
        u = sc / self.ds[path_index]
        k = np.minimum(u.astype(np.intp), self.n_samples[path_index] - 2)
        i0 = path_index * self.kmax + k
        a = self.table[i0]
        out = a + (u - k)[..., None] * (self.table[i0 + 1] - a)
        extra = s - sc
        if extra.any():
            psi = out[..., 3]
            out[..., 0] += extra * np.cos(psi)
            out[..., 1] += extra * np.sin(psi)
            out[..., 4] = np.where(extra != 0.0, 0.0, out[..., 4])
        return out


def _age_reference_s(channel) -> np.ndarray:
    """``(E, S, R)`` time from which a receiver counts a message's age (s): its sending time
    when the channel is timestamped, else its reception time (both ``-inf`` if never)."""
    if channel.config.timestamped:
        return channel.last_tx_time_s
    return channel.last_rx_time_s


def power_of_two_at_least(x: float) -> float:
    """Smallest power of two >= max(x, 1)."""
    return float(2.0 ** math.ceil(math.log2(max(float(x), 1.0))))


class ObservationLayout:
    """Names, scales, bounds and builder of the observation of one task.

    Args:
        sim: the task's simulator (for the path bank; read-only).
        lost_distance_m: the task's lost distance (sets the error bound).
        preview_m: arc lengths ahead of the target for the curvature preview (m).
        shared: append the formation's shared part.
        learned_message: the message values are raw action values (no arc-length scaling).
        fine_error_scale_m: append the fine error features at this scale (m); None: none.
        message_fields: the fields of one message (:mod:`auv_envs.core.messages`); every
            field after the first adds ``msg_<k>_<field>`` per observed sender, after the lane.
        observed_senders: ``"all"``: one message block per other vehicle; ``"leader"``: the
            leader's block only; ``"lead"``: the block of the vehicle the receiver coordinates
            with (shared parts of fixed size, see the module docstring).
        leader_timeout_s: the takeover rule's timeout (s) of ``observed_senders="lead"``: a
            vehicle whose messages are missing for this long no longer leads.
    """

    def __init__(
        self,
        sim: Simulator,
        lost_distance_m: float,
        preview_m: tuple[float, ...],
        shared: bool,
        learned_message: bool = False,
        fine_error_scale_m: float | None = None,
        message_fields: tuple[str, ...] = ("s_1",),
        observed_senders: str = "all",
        leader_timeout_s: float = 10.0,
    ):
        if observed_senders not in OBSERVED_SENDERS:
            raise ValueError(
                f"observed_senders must be one of {OBSERVED_SENDERS}, got {observed_senders!r}"
            )
        cfg = sim.config
        V = sim.n_vehicles
        self.n_agents = V
        self.leader_speed = cfg.leader_speed_mps
        lengths = np.concatenate([sim.bank.lengths, sim.pipeline_bank.lengths])
        self.arc_scale_m = power_of_two_at_least(lengths.max())
        offs = np.abs(np.concatenate([sim.lateral_offsets, sim.along_track_offsets]))
        self.observed_senders = observed_senders
        leader_only = observed_senders in ("leader", "lead") and V > 1
        #: the shared part holds the block of the vehicle each receiver coordinates with
        self.lead_block = bool(shared) and observed_senders == "lead" and V > 1
        if not (math.isfinite(leader_timeout_s) and leader_timeout_s > 0.0):
            raise ValueError(f"leader_timeout_s must be > 0 s, got {leader_timeout_s!r}")
        self.leader_timeout_s = float(leader_timeout_s)
        self.lane_scale_m = power_of_two_at_least(offs.max())
        if leader_only:
            self.lane_scale_m = max(self.lane_scale_m, LEADER_LANE_SCALE_M)
        #: the scale of ``lead_index`` (a power of two > the largest vehicle index)
        self.lead_index_scale = max(LEAD_INDEX_SCALE, power_of_two_at_least(V))
        self.preview_m = np.asarray(preview_m, dtype=float)
        self._paths = PathSampler(sim.bank)
        eb = 2.0 * lost_distance_m / ERR_SCALE
        own = (
            [
                ("s_e", ERR_SCALE, eb),
                ("y_e", ERR_SCALE, eb),
                ("sin_psi_e", 1.0, 1.0),
                ("cos_psi_e", 1.0, 1.0),
                ("psi_e", PSI_SCALE, 1.0),
                ("depth_error", DEPTH_ERR_SCALE, 8.0),
                ("u", SPEED_SCALE, 4.0),
                ("v", SPEED_SCALE, 4.0),
                ("r", YAW_RATE_SCALE, 8.0),
                ("speed_error", SPEED_SCALE, 4.0),
                ("curvature", CURV_SCALE, 16.0),
            ]
            + [(f"curvature_ahead_{p:g}m", CURV_SCALE, 16.0) for p in preview_m]
            + [
                ("target_speed", SPEED_SCALE, 8.0),
                ("progress", 1.0, 1.0),
                ("s", self.arc_scale_m, 1.0),
                ("sin_psi", 1.0, 1.0),
                ("cos_psi", 1.0, 1.0),
                ("depth", DEPTH_SCALE, 8.0),
            ]
        )
        self.own_dim = len(own)
        names = [n for n, _, _ in own]
        scales = [s for _, s, _ in own]
        low = [-b for _, _, b in own]
        high = [b for _, _, b in own]
        self.shared = bool(shared)
        self.learned_message = bool(learned_message)
        self.message_scale = 1.0 if learned_message else self.arc_scale_m
        # per receiver i, the sender of each message block: the other agents j != i in order,
        # or the leader alone (its own row then reads the empty diagonal link: never received);
        # with "lead" the sender changes with what was received (others: the leader, unused)
        if leader_only:
            others = np.zeros((V, 1), dtype=np.intp)
        else:
            others = np.array([[j for j in range(V) if j != i] for i in range(V)], dtype=np.intp)
        self.others = others.reshape(V, -1)
        #: message blocks of the shared part (V - 1, or 1 with ``"leader"`` and ``"lead"``)
        self.n_message_slots = self.others.shape[1] if shared else 0
        K = self.others.shape[1]
        self._snd = self.others  # (V, K) sender index
        self._rcv = np.repeat(np.arange(V)[:, None], K, axis=1)
        self.shared_start = len(names)
        if shared:
            lane = np.stack([sim.lateral_offsets, sim.along_track_offsets], -1)
            self._lane = lane / self.lane_scale_m  # (V, 2)
            if self.lead_block:
                rb = LEAD_RELATIVE_BOUND
                names += list(LEAD_BLOCK[:7])
                scales += [self.message_scale, AGE_SCALE, 1.0, 1.0, self.lead_index_scale]
                scales += [self.lane_scale_m] * 2
                low += [-1.0, 0.0, 0.0, 0.0, 0.0, -rb, -rb]
                high += [1.0, AGE_BOUND, 1.0, 1.0, 1.0, rb, rb]
                # (V, V, 2): receiver i's lane relative to vehicle j's (d_i - d_j, l0_i - l0_j)
                rel = (lane[:, None, :] - lane[None, :, :]) / self.lane_scale_m
                self._relative = np.ascontiguousarray(np.clip(rel, -rb, rb))
            else:
                for k in range(K):
                    names += [f"msg_{k}", f"age_{k}", f"never_{k}"]
                    scales += [self.message_scale, AGE_SCALE, 1.0]
                    low += [-1.0, 0.0, 0.0]
                    high += [1.0, AGE_BOUND, 1.0]
            names += ["lane_d", "lane_l0"]
            scales += [self.lane_scale_m] * 2
            low += [-1.0, -1.0]
            high += [1.0, 1.0]
        #: the message's fields, and the first column of the extra fields' block
        self.message_fields = tuple(message_fields)
        self.extra_start = len(names)
        extra = self.message_fields[1:] if shared and V > 1 else ()
        for k in range(K if extra else 0):
            for f in extra:
                sc, bound = obs_scale(f, self.arc_scale_m)
                names.append(f"msg_lead_{f}" if self.lead_block else f"msg_{k}_{f}")
                scales.append(sc)
                low.append(-bound)
                high.append(bound)
        self._n_extra = len(extra)
        self.fine_error_scale_m = fine_error_scale_m
        self._fine_start = len(names)
        self._gap = False
        if fine_error_scale_m is not None:
            f = float(fine_error_scale_m)
            names += ["s_e_fine", "y_e_fine", "psi_e_fine"]
            #: the divisors of s_e, y_e, psi_e inside tanh (m, m, rad)
            self._fine_div = np.array([f, f, f / FINE_COURSE_DISTANCE_M])
            scales += [1.0, 1.0, 1.0]
            low += [-1.0] * 3
            high += [1.0] * 3
            self._gap = shared and V > 1
            if self._gap:
                names += ["lead_gap", "lead_gap_fine"]
                scales += [1.0, 1.0]
                low += [-1.0] * 2
                high += [1.0] * 2
        self.names = tuple(names)
        self.index = {n: i for i, n in enumerate(names)}
        self.dim = len(names)
        self.scale = np.array(scales)
        self.low = np.array(low)
        self.high = np.array(high)
        self._inv_own = 1.0 / self.scale[: self.own_dim]
        # the compiled builder reads the simulator's compiled observables buffer
        self._use_kernel = tk.HAVE_NUMBA and sim.backend == "numba"
        if shared and V > 1:
            self._others_c = np.ascontiguousarray(self.others)
            self._lane_c = np.ascontiguousarray(self._lane)
        self._low_own, self._high_own = self.low[: self.own_dim], self.high[: self.own_dim]

    def lead_of(self, obs: np.ndarray) -> np.ndarray:
        """The vehicle each row coordinates with, read from ``obs (..., dim)`` (any layout's
        observation with ``observed_senders="lead"``: its ``lead_index``), as integers."""
        if not self.lead_block:
            raise ValueError(
                f"lead_of: the observation holds no lead_index (observed_senders="
                f"{self.observed_senders!r}; it needs 'lead' in a formation)"
            )
        col = self.shared_start + LEAD_BLOCK.index("lead_index")
        return np.rint(obs[..., col] * self.lead_index_scale).astype(np.intp)

    def takeover(self, reference_s: np.ndarray, time_s: np.ndarray) -> np.ndarray:
        """``(E, V)`` the vehicle each receiver coordinates with by the takeover rule (the
        module docstring's ``observed_senders="lead"``), from the channel's age references
        ``(E, S, R)`` (s, ``-inf`` if never) and the time ``(E,)`` (s): the NumPy reference of
        :func:`auv_envs.tasks.kernels.lead_observation`'s choice."""
        E, V = reference_s.shape[0], self.n_agents
        idx = np.arange(V)
        lead = np.array(np.broadcast_to(idx, (E, V)))
        found = np.zeros((E, V), dtype=bool)
        for k in range(V - 1):
            ref = reference_s[:, k, :]  # (E, V) from k to every receiver
            never = ref == -np.inf
            age = (time_s[:, None] - np.where(never, 0.0, ref)) / AGE_SCALE
            age = np.clip(age, 0.0, AGE_BOUND) * AGE_SCALE  # the age as observed
            alive = (age < self.leader_timeout_s) | (never & (k > 0))
            take = ~found & (k < idx) & alive
            lead[take] = k
            found |= take
        return lead

    def extra_slot(self, k: int, field: int) -> int:
        """Observation index of field ``field`` (>= 1) of message slot ``k``."""
        return self.extra_start + k * self._n_extra + field - 1

    def _add_extra(self, out: np.ndarray, sim: Simulator, rows=None) -> np.ndarray:
        """Write the extra fields' block of ``out (E, V, ...)`` (receivers' decoded values /
        scale, clipped; 0 where nothing was received)."""
        if not self._n_extra:
            return out
        ch = sim.channel
        sel = slice(None) if rows is None else rows
        if self.lead_block:  # the sender of each row's block; none where it leads itself
            lead = self.lead_of(out[..., : self._fine_start])
            e, r = np.arange(lead.shape[0])[:, None], np.arange(self.n_agents)[None, :]
            val = ch.last_fields[sel][e, lead, r, 1:][:, :, None, :]  # (E, V, 1, M-1)
            never = (_age_reference_s(ch)[sel][e, lead, r] == -np.inf) | (lead == r)
            never = never[..., None, None]
        else:
            val = ch.last_fields[sel][:, self._snd, self._rcv, 1:]  # (E, V, K, M-1)
            never = (_age_reference_s(ch)[sel][:, self._snd, self._rcv] == -np.inf)[..., None]
        K = self.n_message_slots
        a, b = self.extra_start, self.extra_start + K * self._n_extra
        sc = self.scale[a:b].reshape(K, self._n_extra)
        x = np.where(never, 0.0, np.clip(val / sc, self.low[a:b].reshape(sc.shape),
                                         self.high[a:b].reshape(sc.shape)))  # fmt: skip
        out[..., a:b] = x.reshape(x.shape[0], self.n_agents, -1)
        return out

    def message_slot(self, receiver: int, sender: int) -> int:
        """Observation index of ``msg_k`` holding what ``receiver`` got from ``sender``."""
        hit = np.flatnonzero(self.others[receiver] == sender)
        if self.lead_block:
            raise ValueError(
                "message_slot: with observed_senders='lead' the block's sender changes with "
                "what was received (lead_index says whose it is: lead_of)"
            )
        if not self.shared or hit.size == 0 or receiver == sender:
            raise ValueError(
                f"the observation of vehicle {receiver} holds no message from vehicle {sender} "
                f"(observed_senders={self.observed_senders!r})"
            )
        return self.shared_start + 3 * int(hit[0])

    def build(self, sim: Simulator, rows=None, ob=None) -> np.ndarray:
        """The observation array ``(num_envs, n_agents, dim)`` of the simulator's current state
        (with ``rows``: of those envs only, ``ob`` their ``Simulator.observe_rows`` buffer)."""
        return self.add_fine(self._build_base(sim, rows, ob), sim, rows, ob)

    def add_fine(self, base: np.ndarray, sim: Simulator, rows=None, ob=None) -> np.ndarray:
        """The full observation from ``base`` (every component but the fine error features,
        ``(E, V, dim - n_fine)``): ``base`` itself without them (``rows``, ``ob``: as in
        :meth:`build`)."""
        if self.fine_error_scale_m is None:
            return base
        if rows is None:
            o = sim.observables()
        elif ob is not None:
            o = observables_of(ob)
        else:  # the NumPy reference: the rows of every field
            o = sim.observables()
            o = type(o)(**{f.name: getattr(o, f.name)[rows] for f in dataclasses.fields(o)})
        out = np.empty(base.shape[:-1] + (self.dim,))
        out[..., : self._fine_start] = base
        fine = out[..., self._fine_start : self._fine_start + 3]
        fine[..., 0], fine[..., 1], fine[..., 2] = o.s_e, o.y_e, o.psi_e
        np.tanh(fine / self._fine_div, out=fine)
        if self._gap:
            g = self._lead_gap(sim, o, rows, base)
            out[..., -2] = np.clip(g / ERR_SCALE, -1.0, 1.0)
            out[..., -1] = np.tanh(g / self.fine_error_scale_m)
        return out

    def _lead_gap(self, sim: Simulator, o, rows=None, base=None) -> np.ndarray:
        """``(E, V)`` the dead-reckoned gap to the leader's message (m, see the docstring), of
        the envs ``rows`` (all when None); with ``observed_senders="lead"`` to the message of
        the vehicle each row coordinates with (its ``lead_index`` in ``base``)."""
        sel = slice(None) if rows is None else rows
        if self.learned_message:
            return np.zeros(o.sigma.shape)
        ch = sim.channel
        if self.lead_block:
            lead = self.lead_of(base)
            e, r = np.arange(lead.shape[0])[:, None], np.arange(self.n_agents)[None, :]
            ref = _age_reference_s(ch)[sel][e, lead, r]
            never = (ref == -np.inf) | (lead == r)
            age = sim.time_s[sel, None] - np.where(never, 0.0, ref)
            extra = ch.last_fields[sel][e, lead, r, 1] if self._n_extra else None
            s1 = predicted_s1(self.message_fields, ch.last_value[sel][e, lead, r], extra, age,
                              self.leader_speed)  # fmt: skip
            l0 = sim.along_track_offsets
            g = s1 - (l0[None, :] - l0[lead]) - o.sigma
            return np.where(never, 0.0, g)
        ref = _age_reference_s(ch)[sel, 0, :]  # (E, V) from the leader to every receiver
        never = ref == -np.inf
        age = sim.time_s[sel, None] - np.where(never, 0.0, ref)
        extra = ch.last_fields[sel, 0, :, 1] if self._n_extra else None
        s1 = predicted_s1(self.message_fields, ch.last_value[sel, 0, :], extra, age,
                          self.leader_speed)  # fmt: skip
        g = s1 - sim.along_track_offsets - o.sigma
        g = np.where(never, 0.0, g)
        g[:, 0] = 0.0
        return g

    def _build_base(self, sim: Simulator, rows=None, ob=None) -> np.ndarray:
        """Every component but the fine error features."""
        if self._use_kernel:
            return self._build_compiled(sim, rows, ob)
        if rows is not None:
            return self._build_base(sim)[rows]
        o = sim.observables()
        y = sim.state
        s = y[..., st.S]
        ahead = self._paths.at(sim.path_index[..., None], s[..., None] + self.preview_m)[..., 4]
        v_t = o.v_t
        lengths = sim.bank.lengths[sim.path_index]
        cols = [
            o.s_e,
            o.y_e,
            np.sin(o.psi_e),
            np.cos(o.psi_e),
            o.psi_e,
            o.depth_error,
            y[..., st.U],
            y[..., st.V],
            y[..., st.R],
            v_t - self.leader_speed,
            o.curvature,
        ]
        cols += [ahead[..., k] for k in range(self.preview_m.shape[0])]
        psi = y[..., st.PSI]
        cols += [o.s_dot, s / lengths, s, np.sin(psi), np.cos(psi), y[..., st.Z]]
        own = np.stack(cols, axis=-1)
        own *= self._inv_own
        np.clip(own, self._low_own, self._high_own, out=own)
        if not self.shared:
            return own
        base = np.concatenate([own, self._shared(sim)], axis=-1)
        if not self._n_extra:
            return base
        out = np.zeros(base.shape[:-1] + (self._fine_start,))
        out[..., : base.shape[-1]] = base
        return self._add_extra(out, sim)

    def _build_compiled(self, sim: Simulator, rows=None, ob=None) -> np.ndarray:
        V = sim.n_vehicles
        if rows is None:
            sim.observables()  # fills sim._obs_buffer
            ob, y, pidx, t = sim._obs_buffer, sim.state, sim.path_index, sim.time_s
        else:
            y, pidx, t = sim.state[rows], sim.path_index[rows], sim.time_s[rows]
        E = y.shape[0]
        out = np.empty((E, V, self._fine_start))
        p = self._paths
        own = tk.own_observation_parallel if E * V >= tk.PARALLEL_THRESHOLD else tk.own_observation
        own(
            y, ob, p.table, p.lengths, p.ds, p.n_samples, p.kmax, pidx, self.preview_m,
            self.leader_speed, self._inv_own, self._low_own, self._high_own, out,
        )  # fmt: skip
        if self.shared:
            if V == 1:
                out[..., self.own_dim :] = self._lane
            else:
                ch = sim.channel
                ref, val = _age_reference_s(ch), ch.last_value
                if rows is not None:
                    ref, val = ref[rows], val[rows]
                if self.lead_block:
                    self.write_lead(ref, val, t, out)
                    self._add_extra(out, sim, rows)
                    return out
                shared = (tk.shared_observation_parallel if E * V >= tk.PARALLEL_THRESHOLD
                          else tk.shared_observation)  # fmt: skip
                shared(
                    ref, val, t, self._others_c, float(self.message_scale), AGE_SCALE,
                    AGE_BOUND, self._lane_c, self.own_dim, out,
                )  # fmt: skip
                self._add_extra(out, sim, rows)
        return out

    def write_lead(self, reference_s, value, time_s, out: np.ndarray) -> None:
        """The shared part of ``observed_senders="lead"`` into ``out (E, V, ...)`` (compiled:
        :func:`auv_envs.tasks.kernels.lead_observation`) from the channel's age references and
        last values ``(E, S, R)`` and the time ``(E,)`` (s)."""
        tk.lead_observation(
            reference_s, value, time_s, self.leader_timeout_s, float(self.message_scale),
            AGE_SCALE, AGE_BOUND, self.lead_index_scale, self._relative, self._lane_c,
            self.own_dim, out,
        )  # fmt: skip

    def _shared(self, sim: Simulator) -> np.ndarray:
        ch = sim.channel
        E, V = sim.num_envs, sim.n_vehicles
        lane = np.broadcast_to(self._lane, (E, V, 2))
        if V == 1:
            return np.array(lane)
        if self.lead_block:
            return self._shared_lead(sim, lane)
        K = self.n_message_slots
        rx = _age_reference_s(ch)[:, self._snd, self._rcv]  # (E, V, K)
        never = rx == -np.inf
        val = ch.last_value[:, self._snd, self._rcv]
        blk = np.empty((E, V, K, 3))
        blk[..., 0] = np.where(never, 0.0, np.clip(val / self.message_scale, -1.0, 1.0))
        # never received: no information since the episode began, so the age is t itself
        age = (sim.time_s[:, None, None] - np.where(never, 0.0, rx)) / AGE_SCALE
        blk[..., 1] = np.clip(age, 0.0, AGE_BOUND)
        blk[..., 2] = never
        return np.concatenate([blk.reshape(E, V, 3 * K), lane], axis=-1)

    def _shared_lead(self, sim: Simulator, lane: np.ndarray) -> np.ndarray:
        """The NumPy reference of :meth:`write_lead` (the shared part with ``"lead"``)."""
        ch = sim.channel
        ref, t = _age_reference_s(ch), sim.time_s
        lead = self.takeover(ref, t)  # (E, V)
        E, V = lead.shape
        e, r = np.arange(E)[:, None], np.arange(V)[None, :]
        rx = ref[e, lead, r]
        own = lead == r
        never = (rx == -np.inf) | own  # leading itself: an empty block
        blk = np.empty((E, V, len(LEAD_BLOCK)))
        val = ch.last_value[e, lead, r]
        blk[..., 0] = np.where(never, 0.0, np.clip(val / self.message_scale, -1.0, 1.0))
        age = (t[:, None] - np.where(never, 0.0, rx)) / AGE_SCALE
        blk[..., 1] = np.clip(age, 0.0, AGE_BOUND)
        blk[..., 2] = never
        blk[..., 3] = own
        blk[..., 4] = lead / self.lead_index_scale
        blk[..., 5:7] = self._relative[r, lead]
        blk[..., 7:9] = lane
        return blk
