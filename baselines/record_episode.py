"""Record a gif (or mp4) of the reference policy flying the formation env (``formation_v0``).

Example::

    python -m baselines.record_episode --out results/formation.gif --seconds 120 --every 10
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from agents import AnalyticPolicy
from auv_envs import formation_v0
from auv_envs.render import save_animation


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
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
    args = p.parse_args(argv)
    if args.seconds <= 0 or args.every < 1:
        p.error("--seconds must be > 0 and --every >= 1")
    return args


def record(args: argparse.Namespace) -> Path:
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
    args = parse_args(argv)
    path = record(args)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
