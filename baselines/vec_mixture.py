"""A training distribution made of several env configurations: ``env.mixture`` of the config.

Some conditions cannot vary from episode to episode inside one batched simulator: the acoustic
channel (its modem, its loss model), the fleet size, the vehicle count of a leader failure. A
mixture trains on several of them at once: each entry of ::

    env:
      options: {...}                      # what every entry shares
      mixture:
        - {share: 2, options: {channel: nanomodem}}
        - {share: 1, options: {channel: micromodem, n_followers: 4}}
        - {share: 1, options: {}}         # the shared options alone

is a batched VecEnv of its own (``env.options`` updated by the entry's ``options``), with
``round(num_envs * share / total share)`` of the ``num_envs`` sub-envs (``share``: a number
> 0, 1 when left out; scenarios for the formation kinds; every entry at least one,
:func:`split_counts`), and :class:`ConcatVecEnv` puts them side by side as one SB3 VecEnv:
slots of entry 0 first, then entry 1, ... Sub-env (scenario) ``i`` of the whole is seeded
``seed + i``, as without a mixture. Every entry must give the same observation and action
spaces (a fleet-size mixture needs a follower observation that does not grow with the fleet);
otherwise ``ValueError`` names the entries. Evaluation flies ``env.options`` +
``eval.options`` (one distribution, comparable across runs); the benchmark flies the rest.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["MIXTURE_KEYS", "ConcatVecEnv", "check_mixture", "split_counts"]

#: the keys of one mixture entry
MIXTURE_KEYS = {"share", "options"}


def check_mixture(raw: Any) -> list[dict[str, Any]]:
    """The validated ``env.mixture`` list (entries ``{share: > 0, options: mapping}``);
    ``ValueError`` naming the entry otherwise."""
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"env.mixture must be a non-empty list of {{share, options}}, got {raw!r}")
    out = []
    for k, entry in enumerate(raw):
        where = f"env.mixture[{k}]"
        if not isinstance(entry, Mapping):
            raise ValueError(f"{where} must be a mapping {{share, options}}, got {entry!r}")
        unknown = sorted(set(entry) - MIXTURE_KEYS)
        if unknown:
            raise ValueError(f"{where}: unknown key(s) {unknown}; accepted: {sorted(MIXTURE_KEYS)}")
        share = entry.get("share", 1.0)
        if isinstance(share, bool) or not isinstance(share, int | float) or not share > 0:
            raise ValueError(f"{where}.share must be a number > 0, got {share!r}")
        if not np.isfinite(share):
            raise ValueError(f"{where}.share must be finite, got {share!r}")
        options = entry.get("options") or {}
        if not isinstance(options, Mapping):
            raise ValueError(f"{where}.options must be a mapping of env options, got {options!r}")
        out.append({"share": float(share), "options": dict(options)})
    return out


def split_counts(total: int, shares: Sequence[float]) -> list[int]:
    """``total`` split in proportion to ``shares`` (largest remainder), every part >= 1;
    ``ValueError`` when ``total`` is smaller than the number of parts."""
    n = len(shares)
    if total < n:
        raise ValueError(
            f"num_envs ({total}) must be at least the number of env.mixture entries ({n})"
        )
    w = np.asarray(shares, dtype=float)
    spare = total - n  # one each first, then the rest in proportion
    exact = spare * w / w.sum()
    counts = np.floor(exact).astype(int)
    order = np.argsort(-(exact - counts), kind="stable")
    counts[order[: spare - counts.sum()]] += 1
    return (counts + 1).tolist()


def _same_space(a, b) -> bool:
    return (
        type(a) is type(b)
        and a.shape == b.shape
        and a.dtype == b.dtype
        and np.array_equal(getattr(a, "low", None), getattr(b, "low", None))
        and np.array_equal(getattr(a, "high", None), getattr(b, "high", None))
    )


def _vec_env_base():
    from stable_baselines3.common.vec_env import VecEnv

    return VecEnv


class ConcatVecEnv(_vec_env_base()):
    """SB3 VecEnvs side by side as one (module docstring). ``seed_offsets[k]``: the seed offset
    of part ``k`` (the sub-envs or scenarios before it), so that :meth:`seed` gives scenario
    ``i`` of the whole ``seed + i``."""

    def __init__(self, venvs: Sequence[Any], seed_offsets: Sequence[int]):
        venvs = list(venvs)
        if not venvs or len(seed_offsets) != len(venvs):
            raise ValueError("ConcatVecEnv needs one seed offset per VecEnv, and at least one")
        first = venvs[0]
        for k, v in enumerate(venvs[1:], start=1):
            for what in ("observation_space", "action_space"):
                if not _same_space(getattr(first, what), getattr(v, what)):
                    raise ValueError(
                        f"env.mixture[{k}] gives another {what} than env.mixture[0]: "
                        f"{getattr(v, what)} against {getattr(first, what)} (every entry must "
                        f"give the same spaces: a fleet-size mixture needs an observation that "
                        f"does not grow with the fleet)"
                    )
        self.venvs = venvs
        self.seed_offsets = [int(s) for s in seed_offsets]
        self.counts = [int(v.num_envs) for v in venvs]
        self._bounds = np.cumsum([0] + self.counts)
        super().__init__(int(self._bounds[-1]), first.observation_space, first.action_space)

    def _parts(self, indices) -> list[tuple[int, list[int]]]:
        """``(part, local indices)`` of the global ``indices`` (None: all)."""
        idx = np.asarray(list(self._get_indices(indices)), dtype=int)
        part = np.searchsorted(self._bounds, idx, side="right") - 1
        return [(k, (idx[part == k] - self._bounds[k]).tolist()) for k in np.unique(part)]

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed every part's next reset: scenario ``i`` of the whole gets ``seed + i``."""
        if seed is None:
            seed = int(np.random.default_rng().integers(0, 2**31 - len(self.venvs) * 2**20))
        out: list[int | None] = []
        for v, off in zip(self.venvs, self.seed_offsets, strict=True):
            out += list(v.seed(int(seed) + off))
        return out

    def reset(self):
        obs = np.concatenate([v.reset() for v in self.venvs])
        self._gather_reset_infos()
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(
                f"actions must have {self.num_envs} rows (one per sub-env of the mixture), "
                f"got shape {actions.shape}"
            )
        for v, lo, hi in zip(self.venvs, self._bounds[:-1], self._bounds[1:], strict=True):
            v.step_async(actions[lo:hi])

    def step_wait(self):
        parts = [v.step_wait() for v in self.venvs]
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        dones = np.concatenate([p[2] for p in parts])
        infos = [info for p in parts for info in p[3]]
        self._gather_reset_infos()  # those of the sub-envs that ended and reset
        return obs, rewards, dones, infos

    def _gather_reset_infos(self) -> None:
        """``reset_infos``: the parts' reset infos, in slot order."""
        self.reset_infos = [info for v in self.venvs for info in v.reset_infos]

    def close(self) -> None:
        for v in self.venvs:
            v.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [img for v in self.venvs for img in v.get_images()]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [
            x for k, loc in self._parts(indices) for x in self.venvs[k].get_attr(attr_name, loc)
        ]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        for k, loc in self._parts(indices):
            self.venvs[k].set_attr(attr_name, value, loc)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        return [
            x
            for k, loc in self._parts(indices)
            for x in self.venvs[k].env_method(
                method_name, *method_args, indices=loc, **method_kwargs
            )  # fmt: skip
        ]

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        return [
            x
            for k, loc in self._parts(indices)
            for x in self.venvs[k].env_is_wrapped(wrapper_class, loc)
        ]

    def __repr__(self) -> str:
        return f"ConcatVecEnv(counts={self.counts})"
