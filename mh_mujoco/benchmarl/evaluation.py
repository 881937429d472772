"""What BenchMARL logs of an mh_mujoco task beyond its rewards: the goal figures of the
episodes that ended (success at the task's radius and at REPORT_RADII, coverage, worst-goal
distance), in collection (`collection/episode_end/...`, through the task's `log_info`) and in
evaluation (`eval/...`, through the `EvaluationFigures` callback), and evaluation videos
rendered by the env itself.

BenchMARL's `Logger.log_evaluation` logs rewards alone and calls no task hook, so the
evaluation figures come through BenchMARL's extension point for it, a `Callback`:
`python -m mh_mujoco.benchmarl` installs it, and a Python user passes
`callbacks=[EvaluationFigures()]` to `Experiment`. It also adds the per-episode figures to
BenchMARL's marl-eval JSON (`experiment.create_json`).

Videos: torchrl's csv logger writes its mp4 with torchvision, which the install leaves out
(PyPI's wheel is a CUDA build that does not load beside the CPU torch). Where torchvision is
missing or does not load, the task's render callback gives each csv logger of the experiment
an mp4 writer through imageio-ffmpeg (`mh_mujoco.sim.render.VideoWriter`), the file where
torchrl would put it (`<run>/videos/eval_video_<iteration>.mp4`). Other loggers
(tensorboard, wandb) write videos with their own packages (moviepy), as for any task.
"""

from __future__ import annotations

import functools
import os

import numpy as np
import torch
from benchmarl.experiment.callback import Callback
from tensordict import TensorDictBase
from torchrl.record.loggers.csv import CSVExperiment, CSVLogger

from mh_mujoco.adapters import GOAL_FIGURES
from mh_mujoco.evaluate import REPORT_RADII


def _figure(steps: TensorDictBase, key: str) -> torch.Tensor:
    """(...,) float64 goal figure `key` of `steps` (a batch of ("next", ...) steps): the
    batched env's top-level entry, or the PettingZoo backend's (every agent holds it)."""
    value = steps.get(("next", key), None)
    if value is None:
        value = steps.get(("next", "agents", "info", key))[..., 0]
    return value.reshape(steps.shape).to(torch.float64)


def episode_figures(ends: TensorDictBase) -> dict[str, torch.Tensor]:
    """(E,) per-episode figures of the last steps `ends` (E,) of E episodes: "success" (at
    the task's success radius), "coverage", "worst_goal_distance" (m) and
    "success_rate_at_<r>m" for r in REPORT_RADII (the worst-goal distance within r)."""
    figures = {key: _figure(ends, key) for key in GOAL_FIGURES}
    for radius in REPORT_RADII:
        worst = figures["worst_goal_distance"]
        figures[f"success_rate_at_{radius:.1f}m"] = (worst <= radius).to(torch.float64)
    return figures


def collection_figures(batch: TensorDictBase) -> dict[str, float]:
    """`collection/episode_end/<figure>` means over the episodes that ended in `batch`."""
    done = batch.get(("next", "done")).reshape(batch.shape)
    if not done.any():
        return {}
    figures = episode_figures(batch[done])
    return {f"collection/episode_end/{key}": value.mean().item() for key, value in figures.items()}


def evaluation_ends(rollouts: list[TensorDictBase]) -> TensorDictBase:
    """(E,) the last step of each evaluation episode: its first done step (BenchMARL cuts
    rollouts there), else its last."""
    ends = []
    for rollout in rollouts:
        done = rollout.get(("next", "done")).reshape(rollout.shape[0])
        index = int(done.nonzero()[0, 0]) if done.any() else rollout.shape[0] - 1
        ends.append(rollout[index])
    return torch.stack(ends)


class EvaluationFigures(Callback):
    """Logs `eval/<figure>` (the means of `episode_figures` over the evaluation's episodes)
    after each BenchMARL evaluation, at the iteration BenchMARL logs its evaluation at, and
    adds the per-episode figures to its marl-eval JSON when it writes one."""

    def on_evaluation_end(self, rollouts: list[TensorDictBase]) -> None:
        if not rollouts:
            return
        experiment = self.experiment
        figures = episode_figures(evaluation_ends(rollouts))
        experiment.logger.log(
            {f"eval/{key}": value.mean().item() for key, value in figures.items()},
            step=experiment.n_iters_performed,
        )
        writer = experiment.logger.json_writer
        if writer is not None:
            writer.write(
                total_frames=experiment.total_frames,
                metrics=figures,
                evaluation_step=experiment.total_frames // experiment.config.evaluation_interval,
            )


@functools.cache
def torchvision_loads() -> bool:
    """Whether torchvision imports here (PyPI's CUDA wheel beside the CPU torch does not:
    "operator torchvision::nms does not exist")."""
    try:
        import torchvision.io  # noqa: F401
    except Exception:  # ImportError, or the RuntimeError of a wheel built for another torch
        return False
    return True


def render_frame(experiment, env) -> np.ndarray:
    """(H, W, 3) uint8: the first evaluation environment now, rendered by the env (BenchMARL
    calls this at every evaluation step); first gives the experiment's csv loggers an mp4
    writer where torchvision is missing or does not load (`Mp4Videos`)."""
    if not torchvision_loads():
        for logger in experiment.logger.loggers:
            if isinstance(logger, CSVLogger) and logger.video_format == "mp4":
                videos = logger.experiment
                if not isinstance(videos.add_video, Mp4Videos):
                    videos.add_video = Mp4Videos(videos)
    return env.render(mode="rgb_array")


class Mp4Videos:
    """`CSVExperiment.add_video` for mp4 through imageio-ffmpeg: the same file (its
    `videos/<tag>_<step>.mp4`) and fps, without torchvision."""

    def __init__(self, experiment: CSVExperiment):
        self.experiment = experiment

    def __call__(
        self, tag: str, vid_tensor: torch.Tensor, global_step: int | None = None, **kwargs
    ):
        from mh_mujoco.sim.render import VideoWriter

        experiment = self.experiment
        if global_step is None:
            global_step = experiment.videos_counter[tag]
            experiment.videos_counter[tag] += 1
        folder = os.path.join(experiment.log_dir, "videos")
        os.makedirs(folder, exist_ok=True)
        video = vid_tensor.reshape(-1, *vid_tensor.shape[-3:])  # (T, C, H, W), C = 1 or 3
        frames = video.expand(-1, 3, -1, -1).permute(0, 2, 3, 1).to(torch.uint8).numpy()
        path = os.path.join(folder, f"{tag}_{global_step}.mp4")
        with VideoWriter(path, fps=kwargs.get("fps", experiment.video_fps)) as writer:
            for frame in frames:
                writer.append(np.ascontiguousarray(frame))
