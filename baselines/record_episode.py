"""Record a gif (or mp4) of a policy flying an episode: a hand-designed policy, a shipped model or
a training run (``--policy NAME_OR_RUN``, :mod:`baselines.replay`), on the env it flies in the
benchmark.

``.gif`` needs Pillow (``pip install -e ".[render]"``), ``.mp4`` imageio with ffmpeg
(``pip install 'imageio[ffmpeg]'``); both are checked, with the arguments and the policy, before
the episode runs, and the file (with its parent folders) is written only at the end. Without
``--policy`` it records the analytic policy (speed law ``--variant``) on the formation.
``python -m baselines.enjoy`` shows the same episodes in a window instead.

Examples::

    python -m baselines.record_episode --out results/formation.gif --seconds 120 --every 10
    python -m baselines.record_episode --policy ppo_pipeline --out results/ppo_pipeline.gif
    python -m baselines.record_episode --policy runs/my_ppo_pipeline --out results/mine.mp4
    python -m baselines.record_episode --policy ilos --env pipeline --out results/ilos.gif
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


def add_policy_args(p: argparse.ArgumentParser) -> None:
    """The options that pick the policy and its episode (shared with :mod:`baselines.enjoy`)."""
    p.add_argument("--policy", default=None, metavar="NAME_OR_RUN",
                   help="a policy of the benchmark (analytic_feedforward, ilos, lapierre, "
                        "analytic_event, analytic_tuned, ...), a shipped model (ppo_pipeline, "
                        "...) or a training run folder; default: analytic_<--variant>")  # fmt: skip
    p.add_argument("--env", choices=("pipeline", "formation"), default=None,
                   help="the env for a hand-designed policy (a trained one flies its own; "
                        "default: formation)")  # fmt: skip
    p.add_argument("--seconds", type=float, default=120.0, help="simulated duration (s)")
    p.add_argument("--variant", choices=("paper", "feedforward"), default="feedforward",
                   help="speed law of the default analytic policy")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="episode seed")
    p.add_argument("--vehicle-model", choices=("kinematic", "dynamic"), default=None,
                   help="vehicle model (default: the env's, dynamic for lapierre)")  # fmt: skip
    p.add_argument("--device", default="cpu", help="torch device of a trained model")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = ArgumentParser(
        prog="python -m baselines.record_episode",
        description="Write an animation of a policy (analytic, baseline or trained) flying "
        "an episode.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--out", type=Path, default=Path("formation.gif"), help="output .gif or .mp4")
    add_policy_args(p)
    p.add_argument("--every", type=int, default=10, help="keep one frame every N steps")
    p.add_argument("--fps", type=int, default=10, help="frames per second of the animation")
    return p.parse_args(argv)


def check_episode_args(args: argparse.Namespace) -> None:
    """``--seconds`` and ``--seed``; ``ValueError`` naming the mistake."""
    if not args.seconds > 0 or args.seconds == float("inf"):
        raise ValueError(f"--seconds must be a finite number > 0, got {args.seconds!r}")
    if args.seed < 0:
        raise ValueError(f"--seed must be an integer >= 0, got {args.seed}")


def check_args(args: argparse.Namespace) -> None:
    """Every argument and the writer's dependencies; ``ValueError`` naming the mistake."""
    check_out_file(args.out)
    check_episode_args(args)
    if args.every < 1:
        raise ValueError(f"--every must be an integer >= 1, got {args.every}")
    if args.fps < 1:
        raise ValueError(f"--fps must be an integer >= 1, got {args.fps}")
    suffix = args.out.suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--out must end in one of {list(FORMATS)}, got {str(args.out)!r}")
    modules, install = FORMATS[suffix]
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise ValueError(f"writing {suffix} needs {', '.join(missing)}: {install}")


def policy_and_env(args: argparse.Namespace, render_mode: str | None):
    """``(spec, env, policy)`` of the arguments (:mod:`baselines.replay`)."""
    from baselines.replay import env_kind_of, make_env, resolve_policy

    policy = f"analytic_{args.variant}" if args.policy is None else args.policy
    spec = resolve_policy(policy, args.device)
    kind = env_kind_of(spec, args.env)
    env = make_env(kind, spec, render_mode, args.seconds, args.vehicle_model)
    return spec, env, spec.make(env)


def record(args: argparse.Namespace) -> Path:
    from auv_envs.render import save_animation
    from baselines.replay import fly_episode

    _, env, policy = policy_and_env(args, "rgb_array")
    frames = []

    def keep(k: int, done: bool) -> None:
        if k % args.every == 0 or done:
            frames.append(env.render())

    fly_episode(env, policy, args.seed, keep)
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
