"""The fused step (one compiled call per step, ``auv_envs.tasks.fused``) equals the stage-by-stage
step bit for bit: observations, rewards, episode ends, infos, and the state left behind (vehicles,
channel, current, coverage), over whole episodes with resets, for every configuration it takes;
and the configurations it does not take fall back to the stage-by-stage step."""

import numpy as np
import pytest
from conftest import assert_same

from auv_envs.tasks import kernels as tk
from auv_envs.tasks.formation import FormationTask
from auv_envs.tasks.fused import FusedStep, fused_unsupported_reason
from auv_envs.tasks.options import FormationOptions, PipelineFollowingOptions
from auv_envs.tasks.pipeline_following import PipelineFollowingTask

pytestmark = pytest.mark.skipif(not tk.HAVE_NUMBA, reason="numba not installed")

#: mean + 2 std = 0.4 m/s: the largest current accepted at the mission speed (MAX_CURRENT_FRACTION)
CURRENT = {"mean_speed_mps": 0.3, "speed_std_mps": 0.05, "direction_std_rad": 0.4}
CASES = [
    ("formation", {}),
    ("formation", {"transmit_gate": False, "broadcast_period_s": 1.0, "current": CURRENT}),
    ("formation", {"message_mode": "learned", "fine_error_scale_m": 0.5}),
    ("formation", {"fine_error_scale_m": 0.5, "vehicle_model": "dynamic"}),
    (
        "formation",
        {
            "channel": {
                "loss_model": "bernoulli",
                "loss_probability": 0.3,
                "quantization": "uniform",
                "message_bits": 12,
            }
        },
    ),  # fmt: skip
    ("formation", {"channel": {"loss_model": "gilbert_elliott", "timestamped": True}}),
    ("formation", {"channel": {"loss_model": "snr", "tdma_slot_s": 0.5}}),
    (
        "formation",
        {
            "n_followers": 6,
            "seabed": {"cross_slope_rad": 0.05},
            "terminate_on_collision": True,
            "pipelines": ["paper", "s_curve"],
        },
    ),  # fmt: skip
    ("single", {}),
    ("single", {"current": CURRENT, "vehicle_model": "dynamic", "fine_error_scale_m": 0.2}),
    ("single", {"pipelines": ["paper", "s_curve", "straight"], "terminate_on_grounding": True}),
    ("single", {"seabed": "rolling", "dt_s": 1.0, "pipelines": ["s_curve"]}),
    ("single", {"vehicle_model": "dynamic", "actuation": "underactuated", "current": CURRENT}),
    ("formation", {"vehicle_model": "dynamic", "actuation": "underactuated"}),
    # long steps: several substeps and swept safety checks over them, on a sloping seabed
    ("formation", {"dt_s": 2.0, "seabed": "rolling", "terminate_on_collision": True}),
    ("single", {"dt_s": 0.5, "vehicle_model": "dynamic", "seabed": "rolling"}),
    # a leader failure, both modes: the stopped leader held in place, the silent one flying
    # on mute; after the timeout the takeover rule hands the lead to follower 1 (then the
    # formation, coverage and episode end are measured about it)
    ("formation", {"leader_failure_time": 1.0, "leader_timeout_s": 2.0}),
    (
        "formation",
        {"leader_failure_time": 0.5, "leader_failure_mode": "silent", "leader_timeout_s": 2.0},
    ),
    # each episode's failure time drawn at reset (auto-resets draw anew), with the mission
    # profile's draws before it
    ("formation", {"leader_failure_time": [0.3, 2.0], "leader_timeout_s": 2.0}),
    (
        "formation",
        {
            "leader_failure_time": [0.5, 3.0],
            "leader_failure_mode": "silent",
            "leader_timeout_s": 2.0,
            "inspection_stops": {"per_100m": 5, "duration_s": [1, 3]},
        },
    ),  # fmt: skip
    (
        "formation",
        {
            "leader_failure_time": 1.5,
            "leader_timeout_s": 2.5,
            "n_followers": 4,
            "dt_s": 0.5,
            "vehicle_model": "dynamic",
            "transmit_gate": True,
            "channel": {"loss_model": "bernoulli", "loss_probability": 0.2},
        },
    ),  # fmt: skip
    # the coordinated vehicle's block (observed_senders="lead", written after the kernel):
    # followers that transmit at random, a leader failure, its takeover and the fine features
    (
        "formation",
        {
            "observed_senders": "lead",
            "n_followers": 4,
            "transmit_gate": True,
            "leader_failure_time": 1.0,
            "leader_timeout_s": 2.0,
            "fine_error_scale_m": 0.5,
        },
    ),  # fmt: skip
    # the modem presets' airtime mode (one transmitter, half duplex, collisions, SNR loss),
    # with every vehicle transmitting (gates), TDMA slots and timestamps
    ("formation", {"channel": "micromodem", "max_cycles": 120}),
    ("formation", {"channel": "nanomodem", "transmit_gate": True}),
    (
        "formation",
        {
            "channel": {"preset": "micromodem", "timestamped": True},
            "transmit_gate": True,
            "n_followers": 3,
            "max_cycles": 120,
        },
    ),  # fmt: skip
    (
        "formation",
        {
            "channel": {
                "preset": "nanomodem",
                "tdma_slot_s": 1.5,
                "tdma_guard_s": 0.2,
                "timestamped": True,
            },
            "transmit_gate": True,
            "leader_failure_time": 1.0,
        },
    ),  # fmt: skip
    (
        "formation",
        {"channel": {"preset": "nanomodem", "loss_model": "gilbert_elliott"}, "dt_s": 0.5},
    ),
    # the leader's mission speed profile is drawn at reset from the env's stream (the step
    # does not read it): loss draws after it, and auto-resets, stay alike on both paths
    (
        "formation",
        {
            "inspection_stops": {"per_100m": 5, "duration_s": [1, 3]},
            "channel": {"loss_model": "bernoulli", "loss_probability": 0.3},
        },
    ),
]


#: the channel's arrays compared after the runs (every counter and the in-flight packets)
CHANNEL_STATE = (
    "tokens", "bits_sent", "dropped_budget", "dropped_busy", "dropped_schedule", "tx_start_s",
    "tx_end_s", "sent_count", "dropped_budget_count", "dropped_busy_count",
    "dropped_schedule_count", "bits_sent_total", "pending_value", "pending_tx_time_s",
    "pending_arrival_s", "last_value", "last_rx_time_s", "last_tx_time_s", "delivered",
    "delivered_count", "lost_count", "overwritten_count", "collided_count",
    "half_duplex_lost_count", "blackout_lost_count", "ge_state", "inflight_value",
    "inflight_tx_time_s", "inflight_rx_start_s", "inflight_rx_end_s", "inflight_occupied",
    "inflight_decodable",
)  # fmt: skip


def _make(kind: str, n_envs: int, fused: bool, **kw):
    kw.setdefault("max_cycles", 70)  # episodes end (and reset) within the runs
    if kind == "formation":
        task = FormationTask(
            FormationOptions.from_kwargs(position_noise_m=3.0, heading_noise_rad=0.3, **kw),
            num_envs=n_envs,
        )
    else:
        task = PipelineFollowingTask(
            PipelineFollowingOptions.from_kwargs(
                position_noise_m=3.0, heading_noise_rad=0.3, **kw
            ),  # fmt: skip
            num_envs=n_envs,
        )
    task.use_fused_step = fused
    if kw.get("backend") == "numpy" and task.sim.channel is not None:
        task.sim.channel.use_kernel = False  # the reference channel too
    return task


def _run(kind: str, n_envs: int, steps: int, fused: bool, **kw):
    """Per step: (obs, rewards, terminated, truncated, infos) copies; then the task."""
    task = _make(kind, n_envs, fused, **kw)
    rng = np.random.default_rng(7)
    task.reset(seeds=np.arange(n_envs))
    out = []
    for k in range(steps):
        # a large spread: vehicles get lost, ground and collide, so episodes end and reset
        a = rng.uniform(-1.5, 1.5, (n_envs, task.n_agents, task.act_dim))
        step = task.step(a)
        out.append(tuple(_copy(x) for x in step))
        done = step[2] | step[3]
        if done.any():
            task.reset_rows(1000 + k + np.arange(int(done.sum())), done)
    return out, task


def _copy(x):
    if isinstance(x, dict):
        return {k: _copy(v) for k, v in x.items()}
    return np.array(x, copy=True)


@pytest.mark.parametrize(("kind", "kw"), CASES)
def test_fused_step_equals_stage_by_stage(kind, kw) -> None:
    fused, ft = _run(kind, 5, 160, True, **kw)
    ref, rt = _run(kind, 5, 160, False, **kw)
    assert isinstance(ft._fused, FusedStep) and rt._fused is None
    assert sum(bool(s[2].any() or s[3].any()) for s in ref) > 0, "no episode ended"
    if "leader_failure_time" in kw:  # the failure (and a short timeout's takeover) happened
        assert any(s[4]["failed"][:, 0].any() for s in ref)
    if "leader_timeout_s" in kw:
        assert any((~s[4]["is_leader"][:, 0]).any() for s in ref), "no takeover"
    for k, (x, y) in enumerate(zip(fused, ref, strict=True)):
        for i, (u, w) in enumerate(zip(x, y, strict=True)):
            assert_same(u, w, f"step {k} item {i}")
    sf, sr = ft.sim, rt.sim
    for name in ("state", "time_s", "step_count", "last_command"):
        np.testing.assert_array_equal(getattr(sf, name), getattr(sr, name), err_msg=name)
    np.testing.assert_array_equal(sf.current.velocity(), sr.current.velocity())
    np.testing.assert_array_equal(sf.rng.counters, sr.rng.counters)
    np.testing.assert_array_equal(ft.coverage._seen, rt.coverage._seen)
    np.testing.assert_array_equal(ft.state(), rt.state())
    np.testing.assert_array_equal(ft.leader, rt.leader)
    if "leader_failure_time" in kw:  # the failure times drawn at every reset
        np.testing.assert_array_equal(ft.leader_failure_time_s, rt.leader_failure_time_s)
    if sf.channel is not None and sf.channel.airtime_mode:  # the airtime machine ran
        assert sr.channel.sent_count.sum() > 0
    if sf.channel is not None:
        for name in CHANNEL_STATE:
            np.testing.assert_array_equal(
                getattr(sf.channel, name), getattr(sr.channel, name), err_msg=name
            )


#: configurations also checked against the NumPy backend (the reference) over whole episodes
NUMPY_CASES = [
    {},
    {"leader_failure_time": 1.0, "leader_timeout_s": 2.0},
    {"leader_failure_time": [0.3, 2.0], "leader_timeout_s": 2.0},
    {"leader_failure_time": 0.5, "leader_failure_mode": "silent", "leader_timeout_s": 2.0},
    # slots anywhere along the pipeline, lanes 3 m apart: start noise redrawn where two
    # vehicles would start within the collision distance (at resets and auto-resets)
    {
        "start": {"positions_m": None},
        "start_arc_length_m": "random",
        "lateral_offsets_m": [0.0, -3.0, 3.0],
        "along_track_offsets_m": 0.0,
    },  # fmt: skip
    {"channel": "micromodem", "transmit_gate": True},
    {"channel": "nanomodem", "transmit_gate": True},
    {"observed_senders": "lead", "leader_failure_time": 1.0, "leader_timeout_s": 2.0},
    {
        "channel": {
            "preset": "nanomodem",
            "tdma_slot_s": 1.5,
            "tdma_guard_s": 0.2,
            "timestamped": True,
        },
        "transmit_gate": True,
    },  # fmt: skip
]


@pytest.mark.parametrize("kw", NUMPY_CASES)
def test_fused_step_equals_numpy_backend(kw) -> None:
    """The fused step gives the NumPy backend's episodes bit for bit (observations, rewards,
    ends, infos, and the state and channel left behind)."""
    fused, ft = _run("formation", 3, 120, True, **kw)
    ref, rt = _run("formation", 3, 120, False, backend="numpy", **kw)
    assert isinstance(ft._fused, FusedStep) and rt.sim.backend == "numpy"
    for k, (x, y) in enumerate(zip(fused, ref, strict=True)):
        for i, (u, w) in enumerate(zip(x, y, strict=True)):
            assert_same(u, w, f"step {k} item {i}")
    np.testing.assert_array_equal(ft.sim.state, rt.sim.state)
    np.testing.assert_array_equal(ft.sim.rng.counters, rt.sim.rng.counters)
    np.testing.assert_array_equal(ft.leader, rt.leader)
    for name in CHANNEL_STATE:
        np.testing.assert_array_equal(
            getattr(ft.sim.channel, name), getattr(rt.sim.channel, name), err_msg=name
        )


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"leader_failure_time": 1.0, "leader_timeout_s": 2.0},
        {"channel": "nanomodem", "transmit_gate": True},
        {"leader_failure_time": [0.3, 2.0], "leader_timeout_s": 2.0},
        {"observed_senders": "lead", "leader_failure_time": 1.0, "leader_timeout_s": 2.0},
    ],
    ids=["default", "failure", "airtime", "failure-range", "lead"],
)
def test_fused_step_threaded_equals_serial(monkeypatch, kw) -> None:
    """Above the batch threshold the fused step runs its stages' prange twins: the same."""
    import auv_envs.core.kernels as ck
    import auv_envs.tasks.coverage as cov
    import auv_envs.tasks.fused as fz

    def run(threshold: int):
        for module in (ck, tk, cov, fz):
            monkeypatch.setattr(module.ck if module is fz else module, "PARALLEL_THRESHOLD",
                                threshold)  # fmt: skip
        out, task = _run("formation", 6, 60, True, **kw)
        assert task._fused.parallel == (threshold == 1)
        return out

    for x, y in zip(run(1), run(10**9), strict=True):
        for u, w in zip(x, y, strict=True):
            assert_same(u, w)


@pytest.mark.parametrize(
    ("kw", "reason"),
    [
        ({"backend": "numpy"}, "NumPy"),
    ],
)
def test_unsupported_configurations_fall_back(kw, reason) -> None:
    task = _make("formation", 2, True, **kw)
    assert reason in fused_unsupported_reason(task)
    task.reset(seeds=np.arange(2))
    obs, *_ = task.step(np.zeros((2, task.n_agents, task.act_dim)))
    assert task._fused is False and np.all(np.isfinite(obs))


def test_own_hooks_of_a_subclass_are_kept() -> None:
    """A task subclass's own ``_after_sim`` (which the kernel cannot run) sends it to the
    stage-by-stage step; its own ``_before_sim`` runs on the fused path too."""

    class Hooked(FormationTask):
        def _after_sim(self) -> None:
            super()._after_sim()
            self.sim.state[:, :, 7] = 0.0  # heave zeroed after every step

    class Faulty(FormationTask):
        def _before_sim(self, command):
            command = command.copy()
            command[:, 1:] = 0.0  # the followers' commands zeroed
            return command

    opts = FormationOptions.from_kwargs(position_noise_m=3.0, heading_noise_rad=0.3)
    hooked = Hooked(opts, num_envs=2)
    assert "_after_sim" in fused_unsupported_reason(hooked)
    hooked.reset(seeds=np.arange(2))
    hooked.step(np.full((2, 3, hooked.act_dim), 0.5))
    assert hooked._fused is False and np.all(hooked.sim.state[:, :, 7] == 0.0)
    runs = []
    for fused in (True, False):
        task = Faulty(opts, num_envs=2)
        task.use_fused_step = fused
        task.reset(seeds=np.arange(2))
        runs.append(task.step(np.full((2, 3, task.act_dim), 0.5)))
        assert (task._fused is not None) == fused
        np.testing.assert_array_equal(task.sim.last_command[:, 1:], 0.0)
    for u, w in zip(*runs, strict=True):
        assert_same(u, w)


@pytest.mark.parametrize("fused", [True, False])
def test_bad_actions_raise_the_same_errors(fused) -> None:
    task = _make("formation", 2, fused)
    task.reset(seeds=np.arange(2))
    a = np.zeros((2, task.n_agents, task.act_dim))
    a[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match=r"non-finite.*agent 'follower_2'.*\(1, 2, 0\)"):
        task.step(a)
    with pytest.raises(ValueError, match="must have shape"):
        task.step(np.zeros((2, task.n_agents)))
    for bad in ("fast", np.full(a.shape, "0.5"), a.astype(complex), np.full(a.shape, None),
                np.ma.masked_array(a, mask=a == 0), np.zeros(a.shape, "m8[s]")):  # fmt: skip
        with pytest.raises(ValueError, match="must (be numeric|not be a masked)"):
            task.step(bad)
    # finite values out of range are clipped, as documented: the same step as at the bounds
    twin = _make("formation", 2, fused)
    twin.reset(seeds=np.arange(2))
    big = np.full((2, task.n_agents, task.act_dim), 7.0)
    out, ref = task.step(big), twin.step(np.ones_like(big))
    for u, w in zip(out, ref, strict=True):
        assert_same(u, w)


@pytest.mark.parametrize(
    "max_steps",
    [10**20, float("inf"), np.int32(40), 40.0, np.uint64(2**63 + 5), np.array([30, 45])],
)
def test_settings_of_any_numeric_type_step_alike(max_steps) -> None:
    """The task's settings read at every step (max_steps, termination flags) may be of any
    numeric type the stage-by-stage step accepts: the fused step gives the same."""
    runs = []
    for fused in (True, False):
        task = _make("formation", 2, fused)
        task.reset(seeds=np.arange(2))
        task.max_steps, task.terminate_on_collision = max_steps, 1
        rng = np.random.default_rng(0)
        runs.append(
            [
                tuple(map(_copy, task.step(rng.uniform(-1, 1, (2, 3, task.act_dim)))))
                for _ in range(50)
            ]
        )
    for x, y in zip(*runs, strict=True):
        for u, w in zip(x, y, strict=True):
            assert_same(u, w)


def test_bad_settings_raise_before_anything_changes() -> None:
    """A setting the step cannot use raises before the step touches the task: the random
    streams (drawn by the lossy channel) and the step count stay as they were."""
    task = _make("formation", 2, True, channel={"loss_model": "gilbert_elliott"})
    task.reset(seeds=np.arange(2))
    counters, count = task.sim.rng.counters.copy(), task.sim.step_count.copy()
    for name, value in (("max_steps", None), ("max_steps", "40"), ("lost_distance_m", "x"),
                        ("max_steps", np.array([1, 2, 3]))):  # fmt: skip
        setattr(task, name, value)
        with pytest.raises((TypeError, ValueError)):
            task.step(np.zeros(task._action_shape))
        np.testing.assert_array_equal(task.sim.rng.counters, counters)
        np.testing.assert_array_equal(task.sim.step_count, count)
        task.max_steps, task.lost_distance_m = 100, 50.0


def test_masked_actions_rejected_on_every_path() -> None:
    for fused in (True, False):
        task = _make("formation", 2, fused)
        task.reset(seeds=np.arange(2))
        a = np.ma.masked_array(np.zeros(task._action_shape), mask=False)
        a.mask[0, 0, 0] = True
        with pytest.raises(ValueError, match="masked"):
            task.step(a)


#: settings a user may change between steps, each to a value that changes the run
CHANGED_SETTINGS = [
    ("task", "max_steps", 14),
    ("task", "terminate_on_collision", False),  # (collisions at 60 m: collision_distance_m)
    ("task", "collision_distance_m", 60.0),
    ("task", "near_miss_distance_m", 80.0),
    ("task", "lost_distance_m", 2.0),
    ("sim", "n_substeps", 7),
    ("layout", "message_scale", 3.0),
]


@pytest.mark.parametrize(("owner", "name", "value"), CHANGED_SETTINGS)
def test_settings_changed_between_steps_take_effect(owner, name, value) -> None:
    """The fused step keeps the arguments built from the task's settings between steps: a
    setting changed after some steps takes effect at the next step, as on the stage-by-stage
    path (and the run differs from one where it is left alone, so the check can fail)."""

    def run(fused: bool, change: bool):
        task = _make("formation", 2, fused, terminate_on_collision=True)
        if name == "terminate_on_collision":
            task.collision_distance_m = 60.0
        task.reset(seeds=np.arange(2))
        rng = np.random.default_rng(3)
        out = []
        for k in range(30):
            if change and k == 8:
                target = {"task": task, "sim": task.sim, "layout": task.layout}[owner]
                setattr(target, name, value)
            out.append(tuple(map(_copy, task.step(rng.uniform(-1.5, 1.5, task._action_shape)))))
        return out

    fused, ref, unchanged = run(True, True), run(False, True), run(True, False)
    for x, y in zip(fused, ref, strict=True):
        for u, w in zip(x, y, strict=True):
            assert_same(u, w)
    with pytest.raises(AssertionError):
        for x, y in zip(fused, unchanged, strict=True):
            for u, w in zip(x, y, strict=True):
                assert_same(u, w)


@pytest.mark.parametrize("n_envs", [1, 3])
def test_returned_arrays_are_not_overwritten_by_later_steps(n_envs) -> None:
    """What a step returns (observations, rewards, ends, every info array) and the terms the
    task keeps are new arrays: later steps leave what a caller holds as it was."""
    task = _make("formation", n_envs, True, channel={"loss_model": "bernoulli"})
    task.reset(seeds=np.arange(n_envs))
    rng = np.random.default_rng(1)
    held = []
    for _ in range(6):
        step = task.step(rng.uniform(-1, 1, task._action_shape))
        held.append((step, tuple(map(_copy, step)), task.last_terms, task.last_terms.copy()))
    for step, copies, terms, terms_copy in held:
        for u, w in zip(step, copies, strict=True):
            assert_same(u, w)
        np.testing.assert_array_equal(terms, terms_copy)


def test_a_pickled_task_steps_as_the_original() -> None:
    """A task that has taken fused steps pickles (its kept compiled arguments are rebuilt for
    the copy, which then steps on its own arrays) and steps as the original does."""
    import pickle

    task = _make("formation", 2, True, channel={"loss_model": "bernoulli"})
    task.reset(seeds=np.arange(2))
    rng = np.random.default_rng(4)
    for _ in range(3):
        task.step(rng.uniform(-1, 1, task._action_shape))
    twin = pickle.loads(pickle.dumps(task))
    state = task.sim.state.copy()
    for _ in range(20):
        a = rng.uniform(-1, 1, task._action_shape)
        for u, w in zip(map(_copy, twin.step(a)), map(_copy, task.step(a)), strict=True):
            assert_same(u, w)
    assert not np.array_equal(state, task.sim.state)  # the original moved on by its own steps


@pytest.mark.parametrize(
    ("kind", "kw"),
    [("single", {}), ("formation", {"n_followers": 1}), ("formation", {"channel": "micromodem"})],
    ids=["no-channel", "channel", "airtime"],
)
def test_one_compiled_packed_step_for_every_channel_kind(monkeypatch, kind, kw) -> None:
    """A task without a channel calls the serial fused step with the argument types of one
    with a channel (placeholders split as the channel's arguments are): one compilation of
    ``packed_step`` (tens of seconds on a cold cache) serves both."""
    import numba

    import auv_envs.tasks.fused as fz

    seen = []
    compiled = fz.packed_step

    def spy(*args):
        seen.append(tuple(numba.typeof(x) for x in args))
        return compiled(*args)

    monkeypatch.setattr(fz, "packed_step", spy)
    types = {}
    for name, (k, options) in {"reference": ("formation", {}), "case": (kind, kw)}.items():
        task = _make(k, 2, True, **options)
        task.reset(seeds=np.arange(2))
        task.step(np.zeros(task._action_shape))
        assert (task.sim.channel is None) == (k == "single")
        types[name] = seen.pop()
    assert types["case"] == types["reference"]
