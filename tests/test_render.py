"""Tests for the top-view renderer, the human window fallback and animation export."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from auv_envs import render as render_mod
from auv_envs.render import HumanWindow, TopViewRenderer, save_animation

W, H = 320, 240


def _straight_scene() -> tuple[np.ndarray, list[np.ndarray]]:
    """Straight 100 m pipeline along +x at y = 0; the vehicle's path lies 40 m south of it."""
    pipe = np.stack([np.linspace(0.0, 100.0, 50), np.zeros(50)], axis=1)
    return pipe, [pipe + np.array([0.0, -40.0])]


def _changed_pixels(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N, 2) (column, row) of pixels that differ between two frames."""
    rows, cols = np.nonzero(np.any(a != b, axis=2))
    return np.stack([cols, rows], axis=1)


@pytest.fixture
def single() -> TopViewRenderer:
    pipe, paths = _straight_scene()
    r = TopViewRenderer(pipe, paths, ["leader"], width_px=W, height_px=H, trail_length=0)
    yield r
    r.close()


def test_frame_shape_and_dtype() -> None:
    pipe, paths = _straight_scene()
    for radius in (None, 15.0):
        r = TopViewRenderer(
            pipe, paths * 2, ["a", "b"], width_px=W, height_px=H, view_radius_m=radius
        )
        frame = r.render(
            np.array([[10.0, 5.0, 30.0], [20.0, -5.0, 30.0]]),
            np.array([0.0, 1.0]),
            links=np.array([[0.0, 1.0], [0.5, 0.0]]),
            status={"t [s]": 1.5, "bits": 128, "mode": "x"},
            formation_slots=np.array([[10.0, 6.0], [21.0, -5.0]]),
        )
        assert frame.shape == (H, W, 3)
        assert frame.dtype == np.uint8
        assert frame.flags.c_contiguous
        r.close()


def test_vehicle_drawn_at_its_position(single: TopViewRenderer) -> None:
    r = single
    nan = np.full((1, 3), np.nan)
    empty = r.render(nan, np.zeros(1))
    centroids = {}
    for name, x in (("left", 10.0), ("right", 90.0)):
        pos = np.array([[x, -20.0, 30.0]])
        frame = r.render(pos, np.zeros(1))
        changed = _changed_pixels(frame, empty)
        assert len(changed) > 30, "vehicle not drawn"
        centroid = changed.mean(axis=0)
        expected = r.world_to_pixel(pos[0, :2])
        assert np.allclose(centroid, expected, atol=4.0), (name, centroid, expected)
        # The changed pixels carry the leader's red.
        px = frame[changed[:, 1], changed[:, 0]].astype(int)
        red = (px[:, 0] > 150) & (px[:, 1] < 90) & (px[:, 2] < 90)
        assert red.sum() > 10
        centroids[name] = centroid
    # 80 m apart in a view about 106 m wide: the drawing moved far to the right.
    assert centroids["right"][0] - centroids["left"][0] > 0.6 * W


def test_heading_points_the_nose(single: TopViewRenderer) -> None:
    r = single
    empty = r.render(np.full((1, 3), np.nan), np.zeros(1))
    pos = np.array([[50.0, -20.0, 0.0]])
    for heading, axis, sign in ((0.0, 0, 1), (np.pi, 0, -1), (np.pi / 2, 1, -1)):
        changed = _changed_pixels(r.render(pos, np.array([heading])), empty)
        centre = r.world_to_pixel(pos[0, :2])[axis]
        ahead = sign * (changed[:, axis] - centre)
        # The dart's nose (0.6 L ahead) reaches further than its tail (0.4 L behind).
        assert ahead.max() > -ahead.min() + 2, heading


def test_links_slots_status_change_the_frame() -> None:
    pipe, paths = _straight_scene()
    r = TopViewRenderer(pipe, paths * 2, ["a", "b"], width_px=W, height_px=H, trail_length=0)
    pos = np.array([[20.0, -10.0, 0.0], [70.0, -10.0, 0.0]])
    psi = np.zeros(2)
    base = r.render(pos, psi)
    assert np.any(r.render(pos, psi, links=np.array([[0, 1], [0, 0]], dtype=bool)) != base)
    assert np.any(r.render(pos, psi, links=np.array([[0.0, 0.0], [0.3, 0.0]])) != base)
    assert np.any(r.render(pos, psi, status={"t [s]": 3.0}) != base)
    assert np.any(r.render(pos, psi, formation_slots=np.array([[40.0, 0.0], [50.0, 0.0]])) != base)
    # Everything optional switched off again reproduces the first frame (caches are clean).
    assert np.array_equal(r.render(pos, psi), base)
    r.close()


@pytest.mark.parametrize("radius", [None, 20.0])
def test_blit_matches_full_redraw(radius: float | None) -> None:
    pipe, paths = _straight_scene()
    kw = {"width_px": W, "height_px": H, "view_radius_m": radius}
    fast = TopViewRenderer(pipe, paths * 2, ["a", "b"], blit=True, **kw)
    slow = TopViewRenderer(pipe, paths * 2, ["a", "b"], blit=False, **kw)
    links = np.array([[0.0, 1.0], [0.4, 0.0]])
    for k in range(4):
        pos = np.array([[10.0 + 5 * k, 3.0, 0.0], [8.0 + 5 * k, -6.0, 0.0]])
        args = (pos, np.full(2, 0.2 * k), links, {"t [s]": float(k)}, pos[:, :2] + 1.0)
        a, b = fast.render(*args), slow.render(*args)
        assert np.mean(np.any(a != b, axis=2)) < 0.002


def test_follow_view_centres_on_fleet() -> None:
    pipe, paths = _straight_scene()
    r = TopViewRenderer(pipe, paths * 2, ["a", "b"], width_px=W, height_px=H, view_radius_m=10.0)
    pos = np.array([[60.0, 30.0, 0.0], [64.0, 26.0, 0.0]])
    r.render(pos, np.zeros(2))
    col, row = r.world_to_pixel(pos[:, :2].mean(axis=0))
    x0, x1 = r._ax.get_xlim()
    y0, y1 = r._ax.get_ylim()
    assert np.isclose(0.5 * (x0 + x1), 62.0) and np.isclose(0.5 * (y0 + y1), 28.0)
    assert min(x1 - x0, y1 - y0) == pytest.approx(20.0)
    assert 0 < col < W and 0 < row < H
    r.close()


def test_trails_grow_cap_and_reset() -> None:
    pipe, paths = _straight_scene()
    r = TopViewRenderer(pipe, paths * 2, ["a", "b"], width_px=W, height_px=H, trail_length=5)
    assert r.trail_xy.shape == (0, 2, 2)
    for k in range(8):
        r.update(np.array([[k, 0.0, 0.0], [k, 1.0, 0.0]]))
        assert len(r.trail_xy) == min(k + 1, 5)
    trail = r.trail_xy
    assert trail.shape == (5, 2, 2)
    np.testing.assert_array_equal(trail[:, 0, 0], [3, 4, 5, 6, 7])  # oldest first
    # Re-submitting the same step (update, then render) does not duplicate it.
    r.update(np.array([[7.0, 0.0, 0.0], [7.0, 1.0, 0.0]]))
    np.testing.assert_array_equal(r.trail_xy[:, 0, 0], [3, 4, 5, 6, 7])
    # render() appends too.
    r.render(np.array([[8.0, 0.0, 0.0], [8.0, 1.0, 0.0]]), np.zeros(2))
    np.testing.assert_array_equal(r.trail_xy[:, 0, 0], [4, 5, 6, 7, 8])
    r.reset()
    assert len(r.trail_xy) == 0
    r.update(np.array([[8.0, 0.0, 0.0], [8.0, 1.0, 0.0]]))  # same as before reset: kept
    assert len(r.trail_xy) == 1
    r.close()
    r0 = TopViewRenderer(pipe, paths, ["a"], width_px=W, height_px=H, trail_length=0)
    r0.update(np.ones((1, 3)))
    assert r0.trail_xy.shape == (0, 1, 2)
    r0.close()


def test_trail_is_drawn() -> None:
    pipe, paths = _straight_scene()
    r = TopViewRenderer(pipe, paths, ["a"], width_px=W, height_px=H, trail_length=50)
    far = np.array([[50.0, -20.0, 0.0]])
    first = r.render(far, np.zeros(1))
    r.reset()
    for x in np.linspace(10.0, 45.0, 20):
        r.update(np.array([[x, -20.0, 0.0]]))
    with_trail = r.render(far, np.zeros(1))
    changed = _changed_pixels(with_trail, first)
    lo, hi = r.world_to_pixel(np.array([[10.0, -20.0], [45.0, -20.0]]))
    inside = (changed[:, 0] > lo[0] + 2) & (changed[:, 0] < hi[0] - 12)
    assert inside.sum() > 20
    r.close()


def test_input_validation() -> None:
    pipe, paths = _straight_scene()
    with pytest.raises(ValueError):
        TopViewRenderer(pipe, paths, ["a", "b"])
    with pytest.raises(ValueError):
        TopViewRenderer(pipe[:, :1], paths, ["a"])
    r = TopViewRenderer(pipe, paths, ["a"], width_px=W, height_px=H)
    with pytest.raises(ValueError):
        r.update(np.zeros((2, 3)))
    with pytest.raises(ValueError):
        r.render(np.zeros((1, 3)), np.zeros(1), links=np.zeros((2, 2)))
    r.close()


def test_import_does_not_load_matplotlib() -> None:
    code = "import sys, auv_envs.render; print('matplotlib' in sys.modules)"
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
        env={"PYTHONPATH": str(root), "PATH": ""},
    )
    assert out.stdout.strip() == "False"


def _frames(n: int = 4) -> list[np.ndarray]:
    frames = []
    for k in range(n):
        f = np.zeros((24, 32, 3), np.uint8)
        f[:, 8 * k : 8 * k + 8] = (255, 0, 0)
        frames.append(f)
    return frames


def test_save_animation_gif(tmp_path: Path) -> None:
    from PIL import Image

    path = save_animation(_frames(), tmp_path / "sub" / "anim.gif", fps=10)
    assert path.exists() and path.stat().st_size > 0
    with Image.open(path) as im:
        assert im.n_frames == 4
        assert im.size == (32, 24)


def test_save_animation_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError):
        save_animation([], tmp_path / "a.gif")
    with pytest.raises(ValueError):
        save_animation(_frames(), tmp_path / "a.avi")
    with pytest.raises(ValueError):
        save_animation(
            [np.zeros((4, 4, 3), np.uint8), np.zeros((5, 4, 3), np.uint8)], tmp_path / "a.gif"
        )
    real_find_spec = render_mod.importlib.util.find_spec
    monkeypatch.setattr(
        render_mod.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "imageio_ffmpeg" else real_find_spec(name, *a),
    )
    with pytest.raises(RuntimeError, match=r"\.gif"):
        save_animation(_frames(), tmp_path / "a.mp4")


def test_human_window_headless(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(render_mod.sys, "platform", "linux")
    monkeypatch.setattr(render_mod, "_warned_headless", False)
    window = HumanWindow()
    frame = np.zeros((H, W, 3), np.uint8)
    with caplog.at_level(logging.WARNING, logger=render_mod.__name__):
        window.show(frame)
        window.show(frame)
        HumanWindow().show(frame)
    warnings = [rec for rec in caplog.records if rec.name == render_mod.__name__]
    assert len(warnings) == 1
    assert not window.enabled
    window.close()
    window.close()
