"""The layout of a step's batched infos, one home for every step path (NumPy reference, compiled
stages, fused step): keys, order and which array each key is."""

from __future__ import annotations

import numpy as np

__all__ = ["compiled_safety", "info_dict", "term_views"]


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
