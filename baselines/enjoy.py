"""Watch a policy fly: rl-zoo3's ``enjoy`` for the package's hand-designed policies, shipped
models and training runs.

``python -m baselines.enjoy --policy NAME_OR_RUN [--episodes N] [--render human|rgb_array|none]``
flies ``N`` episodes (seeds ``--seed + i``) of the policy (:mod:`baselines.replay`: the
benchmark's names, a shipped model's name or a run folder, on the env it flies in the
benchmark) and prints each episode's return and errors. ``--render human`` (default) draws the
top view in a matplotlib window as it flies; ``rgb_array`` renders the frames off screen (their
count is printed: a check of rendering without a display); ``none`` only flies. Needs
matplotlib's interactive backend for ``human``; ``python -m baselines.record_episode`` writes
the same episode to a gif or mp4.

Examples::

    python -m baselines.enjoy --policy ppo_formation_residual --episodes 3
    python -m baselines.enjoy --policy runs/my_ppo_pipeline --render none --episodes 10
"""

from __future__ import annotations

import argparse
import sys

from baselines.cli import ArgumentParser, run_main
from baselines.record_episode import add_policy_args, check_episode_args, policy_and_env

RENDERS = ("human", "rgb_array", "none")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.enjoy",
        description="Fly a policy (analytic, baseline, shipped or trained) for a few episodes, "
        "shown in a window.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_policy_args(p)
    p.add_argument("--episodes", type=int, default=1, help="episodes (seeds --seed + i)")
    p.add_argument("--render", choices=RENDERS, default="human",
                   help="human: a window; rgb_array: frames off screen; none: none")  # fmt: skip
    return p.parse_args(argv)


def episode_line(i: int, seed: int, stats: dict[str, float], frames: int | None) -> str:
    parts = [
        f"episode {i} (seed {seed}): {int(stats['steps'])} steps",
        f"return {stats['return']:.2f}",
        f"mean |y_e| {stats['mean_abs_y_e_m']:.3f} m",
    ]
    if "mean_abs_delta_s_m" in stats:
        parts.append(f"mean |Delta s| {stats['mean_abs_delta_s_m']:.3f} m")
    if frames is not None:
        parts.append(f"{frames} frames")
    return ", ".join(parts)


def main(argv: list[str] | None = None) -> int:
    """The command line; user mistakes raise (one ``error: ...`` line, exit status 2)."""
    from baselines.replay import fly_episode

    args = parse_args(argv)
    check_episode_args(args)
    if args.episodes < 1:
        raise ValueError(f"--episodes must be an integer >= 1, got {args.episodes}")
    render = None if args.render == "none" else args.render
    spec, env, policy = policy_and_env(args, render)
    print(f"{spec.name}: {args.episodes} episode(s) of {args.seconds:g} s")
    frames: list[int] = []

    def draw(k: int, done: bool) -> None:
        if render == "rgb_array":
            frames.append(env.render().shape[0])

    for i in range(args.episodes):
        frames.clear()
        seed = args.seed + i
        stats = fly_episode(env, policy, seed, draw)
        print(episode_line(i, seed, stats, len(frames) if render == "rgb_array" else None))
    env.close()
    return 0


if __name__ == "__main__":
    sys.exit(run_main(main))
