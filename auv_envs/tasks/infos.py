"""The layout of a step's batched infos, one home for every step path (NumPy reference, compiled
stages, fused step): keys, order and which array each key is."""

from __future__ import annotations

import numpy as np

__all__ = [
    "BLOCK_FLAG_KEYS",
    "BLOCK_FLOAT_KEYS",
    "BlockLayout",
    "InfoBlock",
    "block_infos",
    "compiled_safety",
    "info_dict",
    "term_views",
]

#: the float columns of an :class:`InfoBlock` (``min_separation_m`` only with more than one
#: vehicle), in the batched infos' order; the unweighted reward terms follow them
BLOCK_FLOAT_KEYS = (
    "cross_track_error", "along_track_error", "heading_error", "depth_error", "speed",
    "distance_to_target", "bits_sent", "formation_error", "slot_distance", "altitude_m",
    "min_separation_m",
)  # fmt: skip
#: the flag columns of an :class:`InfoBlock`, in the batched infos' order
BLOCK_FLAG_KEYS = ("lost", "grounded", "collision", "is_leader", "failed")


def info_dict(errors, distance, bits, delta_s, slot_dist, lost, safety, extra, rewards, terms):
    """The batched infos ``{key: (num_envs, n_agents) array}`` of a step (``auv_envs.tasks.base``
    documents the keys). ``errors``: ``(y_e, s_e, psi_e, depth_error, v_t)``, the cross-track,
    along-track, heading and depth errors and the speed through the water (SI units); ``terms``
    the ``{name: (num_envs, n_agents)}`` reward terms (``"reward_terms"``, left out when None)."""
    y_e, s_e, psi_e, depth_error, v_t = errors
    infos = {
        "cross_track_error": y_e,
        "along_track_error": s_e,
        "heading_error": psi_e,
        "depth_error": depth_error,
        "speed": v_t,
        "distance_to_target": distance,
        "bits_sent": bits,
        "formation_error": delta_s,
        "slot_distance": slot_dist,
        "lost": lost,
        **safety,
        **extra,
        "reward": rewards,
    }
    if terms is not None:  # (None: the task's reward_term_infos is off)
        infos["reward_terms"] = terms
    return infos


def compiled_safety(fout: np.ndarray, bout: np.ndarray) -> dict[str, np.ndarray]:
    """The safety infos from the compiled reward kernel's outputs ``fout (3, E, V)`` (altitude,
    min separation, distance) and ``bout (4, E, V)`` (grounded, collision, lost, failed); the
    minimum separation only with more than one vehicle."""
    safety = {"altitude_m": fout[0], "grounded": bout[0]}
    if fout.shape[2] > 1:
        safety["min_separation_m"] = fout[1]
    safety["collision"] = bout[1]
    return safety


def term_views(term_names, stacked: np.ndarray) -> dict[str, np.ndarray]:
    """``{name: (E, V) view}`` of the reward terms ``stacked (E, V, n_terms)``."""
    t = stacked.transpose(2, 0, 1)
    if len(term_names) != t.shape[0]:
        raise ValueError(f"{len(term_names)} term names for {t.shape[0]} reward terms")
    return {name: t[j] for j, name in enumerate(term_names)}  # (no iterator: its end is slow)


class BlockLayout:
    """The layout of a fused step's info blocks while their keys and shape stay the same (one
    object, so an adapter finds its own derived layout in ``cache`` in one look-up)."""

    __slots__ = ("cache",)

    def __init__(self):
        self.cache: dict = {}


class InfoBlock:
    """One step's per-agent infos in two blocks the compiled step writes (``auv_envs.tasks.fused``):
    ``floats (num_envs, n_agents, len(float_keys) + n_terms)`` float64, the infos of
    ``float_keys`` then the unweighted reward terms in ``term_names`` order, and ``flags
    (num_envs, n_agents, 5)`` bool, :data:`BLOCK_FLAG_KEYS`. ``infos`` is the batched infos dict
    whose arrays of ``float_keys`` and ``flag_keys`` are views of these columns (``flag_keys``:
    the flags that are, of :data:`BLOCK_FLAG_KEYS`): an adapter that finds ``block.infos is
    infos`` may read an agent's infos as one row of each block. ``layout``: a
    :class:`BlockLayout`, the same object for every step whose infos have the same keys, or
    None where the task's own extra infos may change them."""

    __slots__ = ("flag_keys", "flags", "float_keys", "floats", "infos", "layout", "term_names")

    def __init__(self, infos, floats, flags, float_keys, flag_keys, term_names, layout=None):
        self.infos, self.floats, self.flags = infos, floats, flags
        self.float_keys, self.flag_keys, self.term_names = float_keys, flag_keys, term_names
        self.layout = layout


def block_infos(floats: np.ndarray, flags: np.ndarray, n_float: int, extra, rewards, terms):
    """:func:`info_dict` of the views of an :class:`InfoBlock`'s ``floats`` (its first
    ``n_float`` columns: :data:`BLOCK_FLOAT_KEYS`, ``min_separation_m`` only when ``n_float``
    is 11) and ``flags``; ``extra``: the task's extra infos (None: the block's ``is_leader`` and
    ``failed``)."""
    # (the column views by unpacking: one C loop rather than an indexing call per column)
    f = floats.transpose(2, 0, 1)
    *errors, distance, bits, delta_s, slot_dist, altitude = f[:10]
    lost, grounded, collision, is_leader, failed = flags.transpose(2, 0, 1)
    safety = {"altitude_m": altitude, "grounded": grounded}
    if n_float > 10:
        safety["min_separation_m"] = f[10]
    safety["collision"] = collision
    if extra is None:
        extra = {"is_leader": is_leader, "failed": failed}
    return info_dict(errors, distance, bits, delta_s, slot_dist, lost, safety, extra, rewards,
                     terms)  # fmt: skip
