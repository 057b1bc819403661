"""Record a gif (or mp4) of the reference policy flying the formation env (``formation_v0``).

``.gif`` needs Pillow (``pip install -e ".[render]"``), ``.mp4`` imageio with ffmpeg
(``pip install 'imageio[ffmpeg]'``); both are checked, with the arguments, before the episode
runs, and the file (with its parent folders) is written only at the end.

Example::

    python -m baselines.record_episode --out results/formation.gif --seconds 120 --every 10
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

from baselines.cli import ArgumentParser, check_out_file, run_main

#: animation formats and the modules (and install command) each needs
FORMATS = {
    ".gif": (("PIL",), 'pip install -e ".[render]"'),
    ".mp4": (("imageio", "imageio_ffmpeg"), "pip install 'imageio[ffmpeg]'"),
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.record_episode",
        description="Write an animation of the analytic policy on formation_v0.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("formation.gif"), help="output .gif or .mp4")
    p.add_argument("--seconds", type=float, default=120.0, help="simulated duration (s)")
    p.add_argument(
        "--variant",
        choices=("paper", "feedforward"),
        default="feedforward",
        help="follower speed law",
    )
    p.add_argument("--every", type=int, default=10, help="keep one frame every N steps")
    p.add_argument("--fps", type=int, default=10, help="frames per second of the animation")
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    p.add_argument("--vehicle-model", choices=("kinematic", "dynamic"), default="kinematic")
    return p.parse_args(argv)


def check_args(args: argparse.Namespace) -> None:
    """Every argument and the writer's dependencies; ``ValueError`` naming the mistake."""
    check_out_file(args.out)
    if not args.seconds > 0 or args.seconds == float("inf"):
        raise ValueError(f"--seconds must be a finite number > 0, got {args.seconds!r}")
    if args.every < 1:
        raise ValueError(f"--every must be an integer >= 1, got {args.every}")
    if args.fps < 1:
        raise ValueError(f"--fps must be an integer >= 1, got {args.fps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")
    suffix = args.out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out must end in one of {list(FORMATS)}, got {str(args.out)!r}")
    modules, install = FORMATS[suffix]
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(f"writing {suffix} needs {', '.join(missing)}: {install}")


def record(args: argparse.Namespace) -> Path:
    from agents import AnalyticPolicy
    from auv_envs import formation_v0
    from auv_envs.render import save_animation

    env = formation_v0.parallel_env(
        render_mode="rgb_array", episode_length_s=args.seconds, vehicle_model=args.vehicle_model
    )
    policy = AnalyticPolicy(env, variant=args.variant)
    obs, _ = env.reset(seed=args.seed)
    policy.reset(seed=args.seed)
    frames = [env.render()]
    k = 0
    while env.agents:
        obs, *_ = env.step(policy.act(obs))
        k += 1
        if k % args.every == 0 or not env.agents:
            frames.append(env.render())
    env.close()
    return save_animation(frames, args.out, fps=args.fps)


def main(argv: list[str] | None = None) -> int:
    """The command line; user mistakes raise (``python -m`` prints them through
    :func:`baselines.cli.run_main` as one ``error: ...`` line, exit status 2)."""
    args = parse_args(argv)
    check_args(args)
    path = record(args)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
