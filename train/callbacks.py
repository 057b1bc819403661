"""SB3 callbacks of the training program: logs, periodic seeded evaluations, checkpoints.

* :class:`EpisodeLogCallback` appends one CSV row per finished training episode, read from the
  ``"episode"`` entry SB3's ``Monitor`` convention puts into the info of the step that ends it
  (the native VecEnvs write it; ``formation_shared`` gets it from ``VecMonitor``): columns
  ``timesteps, episode, env, return, length, lost, wall_s`` (``timesteps``: SB3's transition
  count when the episode ended; ``lost``: empty when the env does not report it; ``wall_s``:
  seconds since the start of this training session, so it restarts on ``--resume``).
* :class:`PeriodicEvalCallback` evaluates the current model every ``every_steps`` transitions on
  the fixed seeded validation episodes (:func:`baselines.evaluation.run_episodes`), appends the
  metrics to ``eval_log.csv``, records them in SB3's logger (``eval/...``, written at the
  evaluation's step, with what else the logger holds, as SB3's ``EvalCallback``) and, when the
  model is the best so far, calls ``on_best(model, metrics)`` (the training program saves
  ``best_model.zip`` there). Best: the smallest share of lost episodes first (a model that loses
  vehicles never beats one that does not: a lost episode ends early and can show a small mean
  error), then the selection metric (``select``: minimised, ``mean_return`` maximised).
* :class:`EnvTermsCallback` records the env's reward terms and errors in SB3's logger (so in
  TensorBoard): per rollout, the mean over steps, sub-envs and learned vehicles of every reward
  term's weighted contribution to the per-step reward (``env/reward_term/<name>``) and of the
  absolute errors |y_e|, |s_e|, |Delta s| in m (``env/abs_cross_track_error_m``, ...). It reads
  the batched task's ``last_terms`` (the unweighted terms of the last step), so it costs one
  array sum per step and needs no info keys.
* :class:`CheckpointCallback` saves the model at the first rollout start after every
  ``every_steps`` transitions (and on demand, :meth:`CheckpointCallback.save`) as
  ``checkpoints/model_<steps>.zip``, with the reward normalisation statistics
  (``vecnormalize_<steps>.pkl``, when the env has them) and, for off-policy algorithms, the
  replay buffer (``replay_buffer_<steps>.pkl``, only the latest kept).
  :func:`latest_checkpoint` finds the newest one for ``--resume``.

* :class:`WallTimeCallback` stops training once ``limit_s`` seconds of wall time have passed
  since its construction (config ``max_wall_time_s``; checked at every step, so PPO stops
  inside a rollout and skips its update, SAC after the step).

Every callback appends to its files when they already exist (``append=True``), after dropping
rows logged past the step the run resumes from.
"""

from __future__ import annotations

import csv
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = [
    "EVAL_LOG_FIELDS",
    "TRAIN_LOG_FIELDS",
    "Checkpoint",
    "CheckpointCallback",
    "EnvTermsCallback",
    "EpisodeLogCallback",
    "PeriodicEvalCallback",
    "WallTimeCallback",
    "latest_checkpoint",
    "truncate_log",
]

TRAIN_LOG_FIELDS = ("timesteps", "episode", "env", "return", "length", "lost", "wall_s")
EVAL_LOG_FIELDS = (
    "timesteps",
    "mean_return",
    "mean_abs_y_e_m",
    "max_abs_y_e_m",
    "mean_abs_delta_s_m",
    "bits_per_s",
    "gate_cost",
    "lost_frac",
    "wall_s",
)
#: reward terms that are minus an absolute error (m): logged as that error too
ERROR_TERMS = {
    "cross_track": "abs_cross_track_error_m",
    "along_track": "abs_along_track_error_m",
    "formation": "abs_formation_error_m",
}
_CKPT = re.compile(r"model_(\d+)\.zip$")


def truncate_log(path: Path, max_timesteps: int) -> int:
    """Drop the rows of CSV ``path`` logged after ``max_timesteps`` (first column); returns the
    number of rows kept (0 when the file does not exist)."""
    if not path.is_file():
        return 0
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return 0
    kept = [r for r in rows[1:] if r and int(float(r[0])) <= max_timesteps]
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([rows[0], *kept])
    return len(kept)


class EpisodeLogCallback(BaseCallback):
    """Write every finished episode's return and length to ``path`` (CSV, module docstring)."""

    def __init__(self, path: Path, verbose: int = 0, append: bool = False):
        super().__init__(verbose)
        self.path = Path(path)
        self.append = append
        self.n_episodes = 0  #: episodes finished in this training session
        self._first = 0  #: episodes already in the log when it is appended to
        self._file = None
        self._writer = None
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        if self.append and self.path.is_file():
            self._first = truncate_log(self.path, self.model.num_timesteps)
            self._file = self.path.open("a", newline="")
            self._writer = csv.writer(self._file)
        else:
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
                    self._first + self.n_episodes,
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
        append: bool = False,
        select: str = "mean_return",
        on_best: Callable[[Any, dict[str, Any]], None] | None = None,
        best: dict[str, Any] | None = None,
    ):
        super().__init__(0)
        self.path = Path(path)
        self.every_steps = int(every_steps)
        self.evaluate = evaluate
        self.log = log
        self.append = append
        self.select = select
        self.on_best = on_best
        #: the best (lost share, selection metric as a cost) so far, lower is better; a resumed
        #: run passes the best.json it had
        self.best_cost = (math.inf, math.inf) if best is None else self._cost(best)
        self.best_steps: int | None = None
        self.last_eval_steps: int | None = None
        self._next = self.every_steps
        self._t0 = time.perf_counter()
        self.rows: list[dict[str, Any]] = []

    def _cost(self, metrics: dict[str, Any]) -> tuple[float, float]:
        value = float(metrics[self.select])
        # failed_frac: lost, grounded or collided (older metrics: lost_frac meant the same)
        lost = float(metrics.get("failed_frac", metrics.get("lost_frac", 0.0)))
        return (lost, -value if self.select == "mean_return" else value)

    def _on_training_start(self) -> None:
        if self.append and self.path.is_file():
            truncate_log(self.path, self.model.num_timesteps)
        else:
            with self.path.open("w", newline="") as f:
                csv.writer(f).writerow(EVAL_LOG_FIELDS)
        if self.every_steps > 0:  # the next multiple of every_steps (a resumed run is past 0)
            self._next = (self.model.num_timesteps // self.every_steps + 1) * self.every_steps
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.every_steps <= 0 or self.num_timesteps < self._next:
            return True
        while self._next <= self.num_timesteps:
            self._next += self.every_steps
        self.evaluate_now()
        return True

    def evaluate_now(self) -> dict[str, Any]:
        """Evaluate the model now (also called once more at the end of training); returns the
        metrics."""
        steps = int(self.model.num_timesteps)
        m = self.evaluate(self.model)
        self.last_eval_steps = steps
        row = {k: m.get(k, "") for k in EVAL_LOG_FIELDS}
        row["timesteps"] = steps
        row["wall_s"] = round(time.perf_counter() - self._t0, 3)
        self.rows.append(row)
        with self.path.open("a", newline="") as f:
            csv.writer(f).writerow([row[k] for k in EVAL_LOG_FIELDS])
        for k in EVAL_LOG_FIELDS[1:-1]:
            v = m.get(k)
            if isinstance(v, (int, float)) and np.isfinite(v):
                self.logger.record(f"eval/{k}", float(v))
        self.logger.dump(steps)  # at the step of the evaluation, as SB3's EvalCallback
        value = m.get(self.select)
        best = ""
        if isinstance(value, (int, float)) and np.isfinite(value):
            if self._cost(m) < self.best_cost:
                self.best_cost = self._cost(m)
                self.best_steps = int(steps)
                best = f" (best {self.select} so far)"
                if self.on_best is not None:
                    self.on_best(self.model, m)
        ds = m.get("mean_abs_delta_s_m")
        ds_txt = f", mean |Delta s| {ds:.4f} m" if isinstance(ds, float) and np.isfinite(ds) else ""
        self.log(
            f"[eval @ {steps} steps] mean return {m['mean_return']:.2f}, "
            f"mean |y_e| {m['mean_abs_y_e_m']:.4f} m{ds_txt}, lost {m['lost_frac']:.0%}{best}"
        )
        return m


def _task_and_agents(venv) -> tuple[Any, np.ndarray | None]:
    """The batched task under an SB3 VecEnv (through its wrappers) and the indices of its
    learned vehicles (None: all)."""
    v = venv
    while not hasattr(v, "task") and hasattr(v, "venv"):
        v = v.venv
    if hasattr(v, "task"):
        return v.task, None
    if hasattr(v, "vector_env"):  # FormationSB3VecEnv: the followers learn
        return v.vector_env.task, np.asarray(v.learned_agents)
    raise TypeError(f"no batched auv_envs task under {type(venv).__name__}")


class EnvTermsCallback(BaseCallback):
    """Reward terms and errors of the env, per rollout, into SB3's logger (module docstring)."""

    def __init__(self, venv):
        super().__init__(0)
        v = venv
        while not hasattr(v, "venvs") and hasattr(v, "venv"):
            v = v.venv
        # an env.mixture (baselines.vec_mixture.ConcatVecEnv): every part's task
        self.parts = [_task_and_agents(p) for p in getattr(v, "venvs", [venv])]
        task = self.parts[0][0]
        self.names = tuple(task.term_names)
        inner = getattr(task, "inner", task)  # FormationFollowerTask wraps one
        self.weights = np.asarray(getattr(task, "weights", inner.weights), dtype=float)
        self._sum = np.zeros(len(self.names))
        self._steps = 0

    def _on_step(self) -> bool:
        rows = []
        for task, agents in self.parts:
            terms = task.last_terms  # (E, V, n_terms), unweighted
            if agents is not None:
                terms = terms[:, agents]
            rows.append(terms.reshape(-1, terms.shape[-1]))
        self._sum += np.concatenate(rows).mean(axis=0)
        self._steps += 1
        return True

    def _on_rollout_end(self) -> None:
        if self._steps == 0:
            return
        mean = self._sum / self._steps
        for name, w, v in zip(self.names, self.weights, mean, strict=True):
            self.logger.record_mean(f"env/reward_term/{name}", float(w * v))
            if name in ERROR_TERMS:
                self.logger.record_mean(f"env/{ERROR_TERMS[name]}", float(-v))
        self._sum[:] = 0.0
        self._steps = 0


@dataclass(frozen=True)
class Checkpoint:
    """The files of one checkpoint (``None``: not saved)."""

    steps: int
    model: Path
    vecnormalize: Path | None
    replay_buffer: Path | None


def latest_checkpoint(folder: Path) -> Checkpoint | None:
    """The checkpoint with the most steps in ``folder`` (``None`` when there is none)."""
    folder = Path(folder)
    found = [
        (int(m.group(1)), p) for p in folder.glob("model_*.zip") if (m := _CKPT.search(p.name))
    ]
    if not found:
        return None
    steps, model = max(found)
    vn = folder / f"vecnormalize_{steps}.pkl"
    rb = folder / f"replay_buffer_{steps}.pkl"
    return Checkpoint(steps, model, vn if vn.is_file() else None, rb if rb.is_file() else None)


class CheckpointCallback(BaseCallback):
    """Save a checkpoint into ``folder`` every ``every_steps`` transitions (0: only on
    :meth:`save`); see the module docstring for the files."""

    def __init__(self, folder: Path, every_steps: int, log: Callable[[str], None] = print):
        super().__init__(0)
        self.folder = Path(folder)
        self.every_steps = int(every_steps)
        self.log = log
        self._next = self.every_steps
        self.saved: list[int] = []

    def _on_training_start(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        if self.every_steps > 0:
            self._next = (self.model.num_timesteps // self.every_steps + 1) * self.every_steps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # between rollouts the state is whole: every counted step is trained on (PPO) or in
        # the replay buffer (SAC stores a step's transition only after the callbacks' on_step)
        if self.every_steps > 0 and self.model.num_timesteps >= self._next:
            while self._next <= self.model.num_timesteps:
                self._next += self.every_steps
            self.save(self.model)

    def save(self, model) -> Checkpoint:
        """Write a checkpoint of ``model`` at its current step count; returns its files."""
        self.folder.mkdir(parents=True, exist_ok=True)
        steps = int(model.num_timesteps)
        path = self.folder / f"model_{steps}.zip"
        model.save(path)
        vn = model.get_vec_normalize_env()
        vn_path = None
        if vn is not None:
            vn_path = self.folder / f"vecnormalize_{steps}.pkl"
            vn.save(str(vn_path))
        rb_path = None
        if getattr(model, "replay_buffer", None) is not None:
            rb_path = self.folder / f"replay_buffer_{steps}.pkl"
            model.save_replay_buffer(rb_path)
            for old in self.folder.glob("replay_buffer_*.pkl"):  # they are large: keep one
                if old != rb_path:
                    old.unlink()
        self.saved.append(steps)
        self.log(f"[checkpoint @ {steps} steps] {path}")
        return Checkpoint(steps, path, vn_path, rb_path)


class WallTimeCallback(BaseCallback):
    """Stop ``model.learn`` once ``limit_s`` seconds (wall clock, from construction or from
    ``start``, a ``time.perf_counter()`` reading) have passed; ``stopped`` says whether it did."""

    def __init__(self, limit_s: float, start: float | None = None):
        super().__init__()
        self.limit_s = float(limit_s)
        self.start = time.perf_counter() if start is None else float(start)
        self.stopped = False

    def _on_step(self) -> bool:
        if time.perf_counter() - self.start >= self.limit_s:
            self.stopped = True
            return False
        return True
