"""SB3 callbacks of the training program: an episode log and periodic seeded evaluations.

* :class:`EpisodeLogCallback` appends one CSV row per finished training episode, read from the
  ``"episode"`` entry SB3's ``Monitor`` convention puts into the info of the step that ends it
  (the native VecEnvs write it; ``formation_shared`` gets it from ``VecMonitor``): columns
  ``timesteps, episode, env, return, length, lost, wall_s`` (``timesteps``: SB3's transition
  count when the episode ended; ``lost``: empty when the env does not report it).
* :class:`PeriodicEvalCallback` evaluates the current model every ``every_steps`` transitions on
  the fixed seeded evaluation episodes (:func:`train.evaluation.run_episodes`) and appends the
  metrics to ``eval_log.csv``.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["EVAL_LOG_FIELDS", "EpisodeLogCallback", "PeriodicEvalCallback", "TRAIN_LOG_FIELDS"]

TRAIN_LOG_FIELDS = ("timesteps", "episode", "env", "return", "length", "lost", "wall_s")
EVAL_LOG_FIELDS = (
    "timesteps",
    "mean_return",
    "mean_abs_y_e_m",
    "max_abs_y_e_m",
    "mean_abs_delta_s_m",
    "lost_frac",
    "wall_s",
)


class EpisodeLogCallback(BaseCallback):
    """Write every finished episode's return and length to ``path`` (CSV, module docstring)."""

    def __init__(self, path: Path, verbose: int = 0):
        super().__init__(verbose)
        self.path = Path(path)
        self.n_episodes = 0
        self._file = None
        self._writer = None
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._file = self.path.open("w", newline="")
        self._writer = csv.writer(self._file)
        self._writer.writerow(TRAIN_LOG_FIELDS)
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        infos = self.locals.get("infos") or ()
        for i, info in enumerate(infos):
            ep = info.get("episode")
            if ep is None:
                continue
            self.n_episodes += 1
            lost = info.get("lost", "")
            self._writer.writerow(
                [
                    self.num_timesteps,
                    self.n_episodes,
                    i,
                    f"{float(ep['r']):.6g}",
                    int(ep["l"]),
                    int(bool(lost)) if lost != "" else "",
                    f"{time.perf_counter() - self._t0:.3f}",
                ]
            )
        return True

    def _on_rollout_end(self) -> None:
        if self._file is not None:
            self._file.flush()

    def _on_training_end(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class PeriodicEvalCallback(BaseCallback):
    """Every ``every_steps`` transitions, ``evaluate(model) -> metrics`` appended to ``path``."""

    def __init__(
        self,
        path: Path,
        every_steps: int,
        evaluate: Callable[[Any], dict[str, Any]],
        log: Callable[[str], None] = print,
    ):
        super().__init__(0)
        self.path = Path(path)
        self.every_steps = int(every_steps)
        self.evaluate = evaluate
        self.log = log
        self._next = self.every_steps
        self._t0 = time.perf_counter()
        self.rows: list[dict[str, Any]] = []

    def _on_training_start(self) -> None:
        with self.path.open("w", newline="") as f:
            csv.writer(f).writerow(EVAL_LOG_FIELDS)
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.every_steps <= 0 or self.num_timesteps < self._next:
            return True
        while self._next <= self.num_timesteps:
            self._next += self.every_steps
        m = self.evaluate(self.model)
        row = {k: m.get(k, "") for k in EVAL_LOG_FIELDS}
        row["timesteps"] = self.num_timesteps
        row["wall_s"] = round(time.perf_counter() - self._t0, 3)
        self.rows.append(row)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([row[k] for k in EVAL_LOG_FIELDS])
        self.log(
            f"[eval @ {self.num_timesteps} steps] mean return {m['mean_return']:.2f}, "
            f"mean |y_e| {m['mean_abs_y_e_m']:.3f} m, lost {m['lost_frac']:.0%}"
        )
        return True
