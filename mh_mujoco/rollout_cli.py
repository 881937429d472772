"""The `rollout`, `render` and `view` subcommands (`register(subparsers)`, called by cli.py).

mh-mujoco rollout (RUN_DIR | TASK --policy random|heuristic) [--episodes N] [--seed S]
                  --out FILE.rollout.npz [--video FILE.mp4|.gif] [--view oblique|top]
                  [--arena NAME|FILE.xml]
mh-mujoco render ROLLOUT --out FILE.mp4|FILE.gif|FILE.png [--frames 0,10,40] [--episode E]
                 [--width W] [--height H] [--fps F] [--trail S] [--view oblique|top] [--shadows]
mh-mujoco view PATH [--host 127.0.0.1] [--port 8080] [--export FILE.html]
(render and view: [--max-rollout-mib MIB], the cap on a rollout's expanded size)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from mh_mujoco.cli_args import positive_float as _positive_float
from mh_mujoco.cli_args import positive_int as _positive_int
from mh_mujoco.cli_args import seed as seed_arg
from mh_mujoco.errors import UserError

POLICIES = ("random", "heuristic")
IMAGE_SUFFIXES = (".png",)
VIEWS = ("oblique", "top")  # the keys of mh_mujoco.sim.render.VIEWS (not imported: no GL here)


def _fps(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected frames per second, got {text!r}") from None
    if not 0.1 <= value <= 240:
        raise argparse.ArgumentTypeError(f"expected 0.1..240 frames per second, got {value:g}")
    return value


def _steps(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of steps, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected 0 or more steps, got {value}")
    return value


def _size(text: str) -> int:
    value = _positive_int(text)
    if not 16 <= value <= 4096:
        raise argparse.ArgumentTypeError(f"expected 16..4096 pixels, got {value}")
    return value


def _frame_list(text: str) -> list[int]:
    try:
        frames = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated frame numbers like 0,10,40, got {text!r}"
        ) from None
    if not frames or min(frames) < 0:
        raise argparse.ArgumentTypeError(
            f"expected non-negative frame numbers like 0,10,40, got {text!r}"
        )
    return frames


def check_output_path(path: str | Path, suffixes: tuple[str, ...]) -> Path:
    """Refuse (UserError) an output path with another suffix or in a missing/unwritable dir."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise UserError(
            f"{path}: unknown output extension {path.suffix or '(none)'!r}; "
            f"valid: {', '.join(suffixes)}"
        )
    parent = path.resolve().parent
    if not parent.is_dir():
        raise UserError(f"{path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UserError(f"{path}: not writable")
    if path.is_dir():
        raise UserError(f"{path}: is a directory; give a file name ending in {suffixes[0]}")
    return path


# -- policies -------------------------------------------------------------------------------------
def run_dir_env_policy(run_dir: Path, num_envs: int, seed: int, arena: str | None = None):
    """(env, policy, label) of a run dir's latest checkpoint, acting deterministically (with
    `arena`: on the run's task with only its arena replaced)."""
    from mh_mujoco.learn.policy import load_run_policy

    run = load_run_policy(run_dir, num_envs, seed, arena=arena)
    return run.env, run.policy, f"{run.algo}:{Path(run_dir).name}/{run.checkpoint.name}"


def scripted_env_policy(
    task_name: str, policy_name: str, num_envs: int, seed: int, arena: str | None = None
):
    """(env, policy, label) of a scripted policy on a task's flat env (with `arena`: the task
    with only its arena replaced)."""
    from mh_mujoco.policies import scripted_env_policy as build

    task = task_name
    if arena is not None:
        from mh_mujoco.arenas import with_arena
        from mh_mujoco.task import load_task

        task = with_arena(load_task(task_name), arena)
    env, policy = build(task, policy_name, num_envs, seed)
    return env, policy, policy_name


# -- rendering a rollout ------------------------------------------------------------------------
def make_renderer(rollout, width: int, height: int, shadows: bool = False, view: str = "oblique"):
    """A SceneRenderer of a Rollout's embedded scene (compiled afresh from the file's MJCF)."""
    from mh_mujoco.sim.render import SceneRenderer

    radius = float(rollout.header["robot_radius"])
    return SceneRenderer(
        rollout.load_model(),
        rollout.bounds,
        width=width,
        height=height,
        robot_radius=radius,
        view=view,
        shadows=shadows,
    )


# -- commands -----------------------------------------------------------------------------------
def cmd_rollout(args: argparse.Namespace) -> int:
    from mh_mujoco.evaluate import run_episodes
    from mh_mujoco.record import RolloutRecorder, write_rollout
    from mh_mujoco.sim.render import VIDEO_SUFFIXES, VideoWriter, render_episodes

    out = check_output_path(args.out, (".npz",))
    video = check_output_path(args.video, VIDEO_SUFFIXES) if args.video else None
    target = Path(args.target)
    num_envs = min(args.episodes, 64)
    if target.is_dir():
        if args.policy is not None:
            raise UserError("--policy applies to a TASK; a RUN_DIR rolls out its trained policy")
        env, policy, label = run_dir_env_policy(target, num_envs, args.seed, args.arena)
    else:
        if args.policy is None:
            raise UserError(
                f"{args.target!r} is not a run dir; to roll out a task pass "
                f"--policy {{{','.join(POLICIES)}}}"
            )
        env, policy, label = scripted_env_policy(
            args.target, args.policy, num_envs, args.seed, args.arena
        )

    writer: VideoWriter | None = None
    renderer = None
    on_round = None
    if video is not None:
        import mujoco

        from mh_mujoco.sim.render import SceneRenderer

        writer = VideoWriter(video, fps=args.fps or 1.0 / env.task.control_dt)

        def render_round(recorder: RolloutRecorder, round_index: int) -> None:
            nonlocal renderer
            part = recorder.round_arrays(round_index)
            if renderer is None:
                scene = env.scene  # a fresh model: the renderer resizes its offscreen buffer
                model = mujoco.MjModel.from_xml_string(scene.xml, dict(scene.assets))
                renderer = SceneRenderer(
                    model,
                    env.arena.bounds,
                    width=args.width,
                    height=args.height,
                    robot_radius=scene.robot.radius,
                    view=args.view,
                )
            keep = min(env.num_envs, args.episodes - round_index * env.num_envs)
            render_episodes(part, range(keep), renderer, writer, args.trail, args.rays)

        on_round = render_round
    recorder = RolloutRecorder(env, args.episodes, on_round=on_round)
    try:
        run_episodes(env, recorder.wrap(policy), args.episodes, args.seed, on_step=recorder.on_step)
    finally:
        if writer is not None:
            writer.close()
        if renderer is not None:
            renderer.close()
    rollout = recorder.rollout(policy=label, seed=args.seed)
    write_rollout(out, rollout)
    success = rollout.arrays["success"]
    print(
        f"wrote {out}: {rollout.num_episodes} episodes of {rollout.num_frames - 1} steps, "
        f"success {success.mean():.2f}"
        + (f"; video {video} ({writer.frames} frames)" if writer is not None else "")
    )
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from mh_mujoco.record import read_rollout
    from mh_mujoco.sim.render import VIDEO_SUFFIXES, VideoWriter, render_episodes, render_strip

    rollout = read_rollout(args.rollout, max_mib=args.max_rollout_mib)
    if args.frames is not None:
        out = check_output_path(args.out, IMAGE_SUFFIXES)
        bad = [f for f in args.frames if f >= rollout.num_frames]
        if bad:
            raise UserError(
                f"--frames {bad} out of range: the rollout has frames 0..{rollout.num_frames - 1}"
            )
    else:
        out = check_output_path(args.out, VIDEO_SUFFIXES + IMAGE_SUFFIXES)
        if out.suffix.lower() in IMAGE_SUFFIXES:
            raise UserError(
                f"{out}: a .png is a strip of chosen steps; add --frames 0,10,40 "
                "(or write a .mp4 or .gif video)"
            )
    if args.episode is not None and not 0 <= args.episode < rollout.num_episodes:
        raise UserError(
            f"--episode {args.episode} out of range: the rollout has episodes "
            f"0..{rollout.num_episodes - 1}"
        )
    with make_renderer(rollout, args.width, args.height, args.shadows, args.view) as renderer:
        if args.frames is not None:
            import imageio.v3 as iio

            strip = render_strip(
                rollout.arrays,
                renderer,
                args.episode or 0,
                args.frames,
                trail=args.trail,
                dt=float(rollout.header["control_dt"]),
                rays=args.rays,
            )
            iio.imwrite(out, strip)
            print(
                f"wrote {out}: frames {args.frames} of episode {args.episode or 0}, "
                f"{strip.shape[1]}x{strip.shape[0]}"
            )
            return 0
        episodes = list(range(rollout.num_episodes)) if args.episode is None else [args.episode]
        start = time.perf_counter()
        fps = args.fps or 1.0 / float(rollout.header["control_dt"])
        with VideoWriter(out, fps=fps) as writer:
            frames = render_episodes(
                rollout.arrays, episodes, renderer, writer, args.trail, args.rays
            )
        speed = frames / (time.perf_counter() - start)
    print(
        f"wrote {out}: {frames} frames ({len(episodes)} episodes) at {fps:g} fps; "
        f"rendered and encoded {speed:.1f} frames/s"
    )
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    from mh_mujoco.viewer.app import serve
    from mh_mujoco.viewer.export import export_html

    if args.export:
        from mh_mujoco.record import read_rollout

        out = check_output_path(args.export, (".html",))
        source = Path(args.path)
        if source.is_dir():
            raise UserError(f"--export takes one rollout file, and {source} is a directory")
        export_html(
            read_rollout(source, max_mib=args.max_rollout_mib), out, episode=args.episode or 0
        )
        print(f"wrote {out}")
        return 0
    serve(args.path, host=args.host, port=args.port, max_rollout_mib=args.max_rollout_mib)
    return 0


def _add_render_flags(p: argparse.ArgumentParser, video_only: bool = False) -> None:
    p.add_argument("--width", type=_size, default=640, help="image width in pixels (default 640)")
    p.add_argument("--height", type=_size, default=480, help="image height in pixels (default 480)")
    p.add_argument(
        "--fps", type=_fps, default=None, help="video frames per second (default: real time)"
    )
    p.add_argument(
        "--trail", type=_steps, default=10, help="trail length in steps (0: none; default 10)"
    )
    p.add_argument(
        "--view",
        choices=VIEWS,
        default="oblique",
        help="camera: oblique (75 degrees down, the default) or top (straight down)",
    )
    p.add_argument(
        "--rays",
        action="store_true",
        help="draw the range-sensor rays (tasks with TaskSpec.sensing at level 0)",
    )
    if not video_only:
        p.add_argument("--shadows", action="store_true", help="render shadows (about 3x slower)")


def _add_max_rollout_flag(p: argparse.ArgumentParser) -> None:
    from mh_mujoco.record_checks import DEFAULT_MAX_MIB

    p.add_argument(
        "--max-rollout-mib",
        type=_positive_float,
        default=DEFAULT_MAX_MIB,
        metavar="MIB",
        help=f"refuse a rollout that would expand to more (default {DEFAULT_MAX_MIB} MiB)",
    )


def register(subparsers) -> None:
    """Add the `rollout`, `render` and `view` subcommands to the mh-mujoco parser."""
    p = subparsers.add_parser("rollout", help="record episodes to a rollout file (and a video)")
    p.add_argument(
        "target", help="RUN_DIR (trained policy, deterministic), or a TASK name / task file"
    )
    p.add_argument("--policy", choices=POLICIES, help="scripted policy for a TASK")
    p.add_argument(
        "--episodes", type=_positive_int, default=4, help="episodes to record (default 4)"
    )
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the episodes (>= 0)")
    p.add_argument("--out", required=True, help="the rollout file to write (NAME.rollout.npz)")
    p.add_argument("--video", help="also render a video as it goes (.mp4 or .gif)")
    p.add_argument(
        "--arena",
        default=None,
        metavar="NAME|FILE.xml",
        help="roll out the task (or the run's task) with only its arena replaced",
    )
    _add_render_flags(p, video_only=True)
    p.set_defaults(func=cmd_rollout)

    p = subparsers.add_parser(
        "render", help="render a rollout offscreen to a video or a strip of steps"
    )
    p.add_argument("rollout", help="a rollout file (from `mh-mujoco rollout`)")
    p.add_argument("--out", required=True, help="FILE.mp4 | FILE.gif, or FILE.png with --frames")
    p.add_argument(
        "--frames",
        type=_frame_list,
        help="comma-separated steps for a side-by-side strip, e.g. 0,10,40",
    )
    p.add_argument("--episode", type=int, help="only this episode (default: all; the strip: 0)")
    _add_render_flags(p)
    _add_max_rollout_flag(p)
    p.set_defaults(func=cmd_render)

    p = subparsers.add_parser("view", help="browse rollouts in a viser web viewer")
    p.add_argument("path", help="a rollout file, or a directory of runs and rollouts")
    p.add_argument(
        "--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)"
    )
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; 0: any free port)")
    p.add_argument(
        "--export", help="write one standalone FILE.html that plays the rollout, and exit"
    )
    p.add_argument("--episode", type=int, help="the episode to export (default 0)")
    _add_max_rollout_flag(p)
    p.set_defaults(func=cmd_view)


if __name__ == "__main__":  # pragma: no cover
    from mh_mujoco.cli import main

    sys.exit(main(sys.argv[1:]))
