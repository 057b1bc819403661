"""Adapter helpers shared by the Gymnasium and PettingZoo environments (no physics, no reward)."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from auv_envs.tasks.coverage import SUMMARY_KEYS

RENDER_MODES = ("human", "rgb_array")
_SEED_HIGH = 2**62
#: per-agent infos that are flags (NumPy bools); the others are NumPy float64 in SI units
BOOL_INFO_KEYS = ("lost", "grounded", "collision", "is_leader", "failed")
#: the single-vehicle task's infos have no formation quantities
FORMATION_INFO_KEYS = ("formation_error", "slot_distance")
#: the unweighted reward term ``name`` is the info ``REWARD_TERM_PREFIX + name`` (one float)
REWARD_TERM_PREFIX = "reward_term_"
#: the episode's inspection coverage (``auv_envs.tasks.coverage.SUMMARY_KEYS``, prefixed):
#: 0 at every step but the one that ends the episode
COVERAGE_INFO_KEYS = tuple(f"coverage_{k}" for k in SUMMARY_KEYS)
#: task infos that are not passed on: ``reward`` is the step's reward itself (and the name
#: collides with TorchRL's reward entry)
DROPPED_TASK_INFOS = ("reward",)


#: the observation dtypes the envs accept (``obs_dtype=``): float64, the simulator's own (default),
#: or float32, what torch networks take (observations cast once, in the env)
OBS_DTYPES = ("float64", "float32")


def check_obs_dtype(obs_dtype) -> np.dtype:
    """``obs_dtype`` (``"float64"``, ``"float32"``, or the NumPy type / dtype) as a NumPy dtype;
    ``ValueError`` naming ``obs_dtype`` and the accepted values otherwise."""
    try:
        dtype = np.dtype(obs_dtype) if not isinstance(obs_dtype, bool) else None
    except TypeError:
        dtype = None
    if obs_dtype is None or dtype is None or dtype.name not in OBS_DTYPES:
        raise ValueError(f"obs_dtype must be one of {list(OBS_DTYPES)}, got {obs_dtype!r}")
    return dtype


def obs_box(low, high, dtype) -> spaces.Box:
    """``Box(low, high)`` in ``dtype`` (the bounds cast first: float32 bounds are the float64
    ones rounded, and every float64 value inside them stays inside once cast)."""
    return spaces.Box(np.asarray(low, dtype=dtype), np.asarray(high, dtype=dtype), dtype=dtype)


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    return render_mode


def draw_seed(np_random: np.random.Generator) -> int:
    """Next episode seed from the env's generator (``reset(seed=None)`` continues a seeded run)."""
    return int(np_random.integers(0, _SEED_HIGH))


def check_seed(seed) -> int:
    """A simulator seed in ``[0, 2**62)`` from any non-negative integer, as Gymnasium accepts.

    Seeds below ``2**62`` are used as they are (so earlier results keep their streams); larger
    ones are hashed into that range by NumPy's ``SeedSequence`` (distinct seeds give distinct
    streams but for a negligible chance of collision)."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    seed = int(seed)
    if seed < _SEED_HIGH:
        return seed
    state = np.random.SeedSequence(seed).generate_state(1, dtype=np.uint64)[0]
    return int(state) % _SEED_HIGH


def check_vector_seed(seed, num_envs: int, none_entries: bool) -> list[int | None] | None:
    """The per-sub-env seeds of a vector env's ``reset(seed=...)``.

    ``None`` -> ``None`` (every sub-env draws its own); an integer ``s >= 0`` ->
    ``[s', s' + 1, ..., s' + num_envs - 1]`` with ``s' = check_seed(s)``; a sequence (list,
    tuple, array) of ``num_envs`` integers ``>= 0`` (``None`` entries too when
    ``none_entries``) -> those, checked. Anything else (a float, a string, a wrong length)
    raises ``ValueError`` naming ``seed`` and what is accepted."""
    if seed is None:
        return None
    if isinstance(seed, np.ndarray) and seed.ndim == 0:
        seed = seed[()]
    entries = " or None" if none_entries else ""
    accepted = (
        f"seed must be None, an integer >= 0 or a list of {num_envs} integers >= 0{entries} "
        "(one per sub-env)"
    )
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
        if seed < 0:
            raise ValueError(f"{accepted}, got {seed!r}")
        s0 = check_seed(seed)
        return [s0 + i for i in range(num_envs)]
    if isinstance(seed, (str, bytes)) or not hasattr(seed, "__len__"):
        raise ValueError(f"{accepted}, got {seed!r} ({type(seed).__name__})")
    items = list(seed)
    if len(items) != num_envs:
        raise ValueError(f"{accepted}, got {len(items)} entries")
    out: list[int | None] = []
    for i, s in enumerate(items):
        if s is None and none_entries:
            out.append(None)
            continue
        try:
            out.append(check_seed(s))
        except ValueError:
            raise ValueError(f"{accepted}, got seed[{i}] = {s!r}") from None
    return out


def task_info_keys(infos: dict, term_names: tuple[str, ...]) -> tuple[list[str], list[str]]:
    """The per-agent ``(num_envs, n_agents)`` task infos an adapter passes on: (float keys,
    bool keys), in the task's order, without :data:`DROPPED_TASK_INFOS` and, for the
    single-vehicle task (no ``formation`` term), without :data:`FORMATION_INFO_KEYS`."""
    drop = DROPPED_TASK_INFOS
    if "formation" not in term_names:
        drop = drop + FORMATION_INFO_KEYS
    fkeys, bkeys = [], []
    for k, v in infos.items():
        if k in drop or not (isinstance(v, np.ndarray) and v.ndim == 2):
            continue
        (bkeys if v.dtype.kind == "b" else fkeys).append(k)
    return fkeys, bkeys


def coverage_columns(infos: dict, num_envs: int) -> list[np.ndarray]:
    """The ``(num_envs,)`` coverage infos in :data:`COVERAGE_INFO_KEYS` order: the task's
    ``infos["coverage"]`` for the envs whose episode ends at this step, 0 everywhere else (and
    for a fraction with no pipeline inspected, which the task reports as NaN): infos stay
    finite, as Gymnasium's determinism check and fixed TorchRL specs want."""
    cov = infos.get("coverage")
    if cov is None:
        zero = np.zeros(num_envs)
        return [zero] * len(SUMMARY_KEYS)
    block = np.array([cov[k] for k in SUMMARY_KEYS], dtype=np.float64)
    return list(np.nan_to_num(block, nan=0.0, copy=False))  # one call for the block


def infos_per_agent(
    infos: dict,
    term_names: tuple[str, ...],
    terms: np.ndarray,
    names,
    indices,
    env_index: int = 0,
    extra: dict | None = None,
    block=None,
) -> dict:
    """``{agent: {key: value}}`` of env ``env_index`` from batched task infos: flat, the same
    keys for every agent at every step, every value a NumPy scalar.

    Keys, in this order: the task's per-agent float infos (:func:`task_info_keys`; float64 in
    SI units), ``reward_term_<name>`` (float64, the unweighted reward terms, ``terms
    (num_envs, n_agents, n_terms)`` in ``term_names`` order), :data:`COVERAGE_INFO_KEYS`
    (float64, 0 but on the step that ends the episode), the flags of :data:`BOOL_INFO_KEYS`
    (``np.bool_``), then ``extra`` (the same value for every agent). NumPy scalars (not Python
    floats) because TorchRL's info reader needs a ``dtype``; float64 is a subclass of ``float``.

    ``block``: the task's :class:`~auv_envs.tasks.infos.InfoBlock` of the step (``task.
    last_info_block``), read when it is the block of ``infos`` and holds every float and flag
    key: each agent's values are then one row of its float block and one of its flag block
    (the same values as the infos' arrays, which are views of it). Otherwise the infos' arrays
    are put together here: one concatenation per dtype.

    Cost: per agent, a copy of a prebuilt dict of the keys updated from one row of each block
    (NumPy scalars are immutable, so the coverage zeros are one shared ``np.float64(0.0)``).
    """
    if block is not None and block.infos is not infos:
        block = None  # another step's (or a reset's infos)
    plan = _plan(infos, term_names, block)
    e = env_index
    if plan.from_block:
        fblock, bblock = block.floats[e], block.flags[e]  # (V, n keys): one row per agent
        if plan.fcols is not None:
            fblock = fblock[:, plan.fcols]
        if plan.bcols is not None:
            bblock = bblock[:, plan.bcols]
        if indices != plan.rows:
            rows = list(indices)
            fblock, bblock = fblock[rows], bblock[rows]
    elif terms.shape[0] == 1:  # (n float keys + n_terms, V) and (n bool keys, V)
        fblock = np.concatenate([infos[k] for k in plan.fkeys] + [terms[0].T], dtype=np.float64)
        bblock = np.concatenate([infos[k] for k in plan.bkeys], dtype=bool)
        fblock, bblock = fblock.T[list(indices)], bblock.T[list(indices)]
    else:
        fblock = np.concatenate([infos[k][e : e + 1] for k in plan.fkeys] + [terms[e].T],
                                dtype=np.float64)  # fmt: skip
        bblock = np.concatenate([infos[k][e : e + 1] for k in plan.bkeys], dtype=bool)
        fblock, bblock = fblock.T[list(indices)], bblock.T[list(indices)]
    template = plan.template
    cov = infos.get("coverage")
    if cov is not None:  # coverage_columns' values (NaN as 0) of env e
        template = template.copy()
        vals = np.nan_to_num(np.array([cov[k][e] for k in SUMMARY_KEYS], dtype=np.float64))
        template.update(zip(COVERAGE_INFO_KEYS, vals, strict=True))
    if extra:
        template = template.copy() if cov is None else template
        template.update(extra)
    fnames, bkeys = plan.fnames, plan.bkeys
    # one iterator over all the agents' rows of each block (C order, contiguous): the zips stop
    # at the keys (the first argument), so each takes exactly one agent's row
    fvals, bvals = iter(fblock.ravel()), iter(bblock.ravel())
    out = {}
    for name, _ in zip(names, indices, strict=True):
        row = template.copy()
        row.update(zip(fnames, fvals, strict=False))
        row.update(zip(bkeys, bvals, strict=False))
        out[name] = row
    return out


class _InfoPlan:
    """The per-agent info layout of one set of task info keys (worked out once): the keys, the
    template dict, and, for an info block, which of its columns hold them."""

    __slots__ = ("bcols", "bkeys", "fcols", "fkeys", "fnames", "from_block", "rows", "template")

    def __init__(self, infos: dict, term_names: tuple[str, ...], block=None):
        self.fkeys, self.bkeys = task_info_keys(infos, term_names)
        self.fnames = self.fkeys + [REWARD_TERM_PREFIX + n for n in term_names]
        keys = self.fnames + list(COVERAGE_INFO_KEYS) + self.bkeys
        self.template = dict.fromkeys(keys, _ZERO)  # every key in order, coverage zeros set
        self.from_block = False
        self.fcols = self.bcols = self.rows = None
        if block is None or tuple(block.term_names) != tuple(term_names):
            return
        fk, bk = block.float_keys, block.flag_keys
        if not (set(self.fkeys) <= set(fk) and set(self.bkeys) <= set(bk)):
            return
        n = len(fk)
        fcols = [fk.index(k) for k in self.fkeys] + [n + j for j in range(len(term_names))]
        bcols = [bk.index(k) for k in self.bkeys]
        shape_f, shape_b = block.floats.shape, block.flags.shape
        self.fcols = None if fcols == list(range(shape_f[2])) else fcols
        self.bcols = None if bcols == list(range(shape_b[2])) else bcols
        self.rows = tuple(range(shape_f[1]))
        self.from_block = True


def _plan(infos: dict, term_names: tuple[str, ...], block=None) -> _InfoPlan:
    if block is not None and block.layout is not None:  # the block's infos keys: one object
        plan = block.layout.cache.get(term_names)
        if plan is None:
            plan = block.layout.cache[term_names] = _InfoPlan(infos, term_names, block)
        return plan
    layout = None if block is None else (block.float_keys, block.flag_keys, block.floats.shape)
    key = (tuple(infos), term_names, layout)
    plan = _PLANS.get(key)
    if plan is None:  # the same keys at (nearly) every step: the layout is worked out once
        plan = _PLANS[key] = _InfoPlan(infos, term_names, block)
    return plan


#: the shared coverage zero of the per-agent infos
_ZERO = np.float64(0.0)
#: infos_per_agent's layouts per (task info keys, term names, info block layout)
_PLANS: dict[tuple, _InfoPlan] = {}


class RenderMixin:
    """Lazy top-view rendering of ``self.task`` (env 0); nothing is built while unused."""

    render_mode: str | None = None
    _renderer = None
    _window = None

    def _render_setup(self):
        from auv_envs.render import HumanWindow, TopViewRenderer

        sim = self.task.sim
        pipe = sim.pipelines[int(sim.pipeline_index[0])]
        stride = max(1, pipe.n_samples // 2000)
        V = sim.n_vehicles
        paths = [sim.bank.tables[int(sim.path_index[0, v])] for v in range(V)]
        self._renderer = TopViewRenderer(
            pipe.xy()[::stride],
            [p.xy()[::stride] for p in paths],
            list(self.task_agent_names),
            show_coverage=True,
            coverage_bin_m=self.task.coverage.bin_width_m,
        )
        self._rendered_pipeline = int(sim.pipeline_index[0])
        if self.render_mode == "human":
            self._window = HumanWindow(type(self).__name__)

    def _render_frame(self) -> np.ndarray:
        sim = self.task.sim
        if self._renderer is None or self._rendered_pipeline != int(sim.pipeline_index[0]):
            self._render_close()
            self._render_setup()
        d = self.task.render_data(0)
        return self._renderer.render(
            d["positions"],
            d["headings"],
            links=d["links"],
            status=d["status"],
            formation_slots=d["slots"],
            coverage=d.get("coverage"),
        )

    def _render_reset(self) -> None:
        if self._renderer is not None:
            self._renderer.reset()

    def _render_track(self) -> None:
        """After a step: keep the trails and show the human window (only when rendering)."""
        if self.render_mode == "human":
            self.render()
        elif self._renderer is not None:
            self._renderer.update(self.task.sim.state[0, :, :3])

    def render(self):
        if self.render_mode is None:
            return None
        frame = self._render_frame()
        if self.render_mode == "human":
            self._window.show(frame)
            return None
        return frame

    def _render_close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        if self._window is not None:
            self._window.close()
        self._renderer = None
        self._window = None

    def close(self) -> None:
        self._render_close()

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_renderer"] = None
        state["_window"] = None
        return state
