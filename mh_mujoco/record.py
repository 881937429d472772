"""Rollout files: recorded episodes with the scene embedded (format: docs/FORMATS.md).

A rollout file is a zip archive (`.npz`-compatible members) holding `header.json`
({"format": "mh_mujoco.rollout", "version": 1, ...}), one `.npy` member per array (leading dims
(E, T+1, ...): E episodes, T real steps, frame 0 the state after reset), `scene.xml` and the
scene's mesh assets under `assets/`. The file alone is enough to render or view the episodes.

`read_rollout` refuses a missing, truncated, corrupt (CRC), foreign or newer file with a
`RolloutError` (a UserError: one line, what is wrong and what is valid).
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mh_mujoco.errors import UserError
from mh_mujoco.files import atomic_write
from mh_mujoco.record_checks import (
    DEFAULT_MAX_MIB,
    MAX_HEADER_BYTES,
    MAX_SCENE_BYTES,
    RolloutRuleError,
    array_bytes,
    check_array_member,
    check_asset_names,
    check_dimension,
    check_header_values,
    check_scene,
    member_infos,
    read_array,
    read_member,
)
from mh_mujoco.sim.rays import ray_ends

FORMAT = "mh_mujoco.rollout"
VERSION = 1
SUFFIX = ".npz"  # recommended: NAME.rollout.npz
HEADER_MEMBER = "header.json"
SCENE_MEMBER = "scene.xml"
ASSET_PREFIX = "assets/"
ARRAY_PREFIX = "arrays/"

# name -> (dtype, shape) with symbols: E episodes, F = T+1 frames, N robots, M goals,
# L = K-1 abstract levels, K levels, Q nq, C nmocap, Y nbody.
ARRAY_SCHEMA: dict[str, tuple[str, tuple[str | int, ...]]] = {
    "qpos": ("float64", ("E", "F", "Q")),
    "mocap_pos": ("float64", ("E", "F", "C", 3)),
    "body_pos": ("float32", ("E", "F", "Y", 3)),
    "body_quat": ("float32", ("E", "F", "Y", 4)),
    "robot_xy": ("float64", ("E", "F", "N", 2)),
    "abstract_xy": ("float64", ("E", "F", "L", "N", 2)),
    "subgoals": ("float64", ("E", "F", "L", "N", 2)),
    "goals": ("float64", ("E", "M", 2)),
    "robot_contacts": ("int32", ("E", "F", "N")),
    "obstacle_contacts": ("bool", ("E", "F", "N")),
    "rewards": ("float32", ("E", "F", "K", "N")),
    "acted": ("bool", ("E", "F", "K")),
    "covered": ("bool", ("E", "F", "M")),
    "coverage": ("float64", ("E", "F")),
    "episode_return": ("float64", ("E",)),
    "success": ("float64", ("E",)),
    "episode_coverage": ("float64", ("E",)),
    "collisions": ("float64", ("E",)),
    "obstacle_hits": ("float64", ("E",)),
}
OPTIONAL_ARRAYS: dict[str, tuple[str, tuple[str | int, ...]]] = {
    # with range sensing at level 0 (header "rays"): R = header["rays"]["num_rays"]
    "rays": ("float32", ("E", "F", "N", "R")),
    "ray_ends": ("float32", ("E", "F", "N", "R", 2)),
}
"""Arrays a rollout holds when its task has them; a reader of version 1 that predates one
ignores it (docs/FORMATS.md)."""
HEADER_KEYS = tuple(
    "format version task policy seed episodes steps num_robots num_goals num_levels "
    "horizons control_dt success_radius bounds robot_radius robot_bodies goal_bodies body_names nq nmocap arrays assets".split()
)


class RolloutError(UserError):
    """A rollout file that cannot be read (missing, truncated, corrupt, foreign, newer)."""


@dataclass(frozen=True)
class Rollout:
    """A recorded rollout: header metadata, arrays of ARRAY_SCHEMA, and the scene.

    Attributes:
        header: the JSON header (task, policy, seed, episodes E, steps T, num_robots N,
            num_goals M, num_levels K, horizons, control_dt, success_radius, bounds
            [[xmin, ymin], [xmax, ymax]], robot_radius, robot_bodies (N,), goal_bodies (M,),
            body_names (Y,), arrays, assets).
        arrays: name -> array with the shapes of ARRAY_SCHEMA (leading E, then F = T+1 frames).
        scene_xml: the composed MJCF text.
        assets: file name -> bytes referenced by `scene_xml`.
        path: the file it was read from (None when built in memory).
    """

    header: dict
    arrays: dict[str, np.ndarray]
    scene_xml: str
    assets: dict[str, bytes] = field(default_factory=dict)
    path: Path | None = None

    @property
    def num_episodes(self) -> int:
        """E."""
        return int(self.header["episodes"])

    @property
    def num_frames(self) -> int:
        """F = T + 1 (frame 0 is the state after reset, frame t after real step t)."""
        return int(self.header["steps"]) + 1

    @property
    def bounds(self) -> np.ndarray:
        """(2, 2) playable rectangle [[xmin, ymin], [xmax, ymax]]."""
        return np.asarray(self.header["bounds"], dtype=np.float64)

    def load_model(self):
        """Compile the embedded scene: a fresh mujoco.MjModel."""
        import mujoco

        where = self.path or "the rollout"
        try:
            model = mujoco.MjModel.from_xml_string(self.scene_xml, dict(self.assets))
        except Exception as exc:  # mujoco raises ValueError, and others for odd inputs
            message = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise RolloutError(
                f"{where}: the embedded scene does not compile ({type(exc).__name__}: {message})"
            ) from None
        found = {"nq": model.nq, "nmocap": model.nmocap, "bodies": model.nbody}
        said = {
            "nq": self.header["nq"],
            "nmocap": self.header["nmocap"],
            "bodies": len(self.header["body_names"]),
        }
        if found != said:
            raise RolloutError(f"{where}: the embedded scene has {found}, the header says {said}")
        return model

    def frame_stats(self, episode: int, frame: int) -> dict[str, float]:
        """The panel figures of one frame: per-level mean reward, coverage, contacts, success."""
        a = self.arrays
        stats = {
            f"reward/level{k}": float(a["rewards"][episode, frame, k].mean())
            for k in range(int(self.header["num_levels"]))
        }
        stats["coverage"] = float(a["coverage"][episode, frame])
        stats["contacts/robot"] = float(a["robot_contacts"][episode, frame].sum() / 2)
        stats["contacts/obstacle"] = float(a["obstacle_contacts"][episode, frame].sum())
        stats["success"] = float(a["success"][episode])
        stats["return"] = float(a["episode_return"][episode])
        return stats


def _dims(header: dict) -> dict[str, int]:
    """The symbols of ARRAY_SCHEMA under `header`; RolloutRuleError for a value that is not a
    sane integer (the shapes are computed from these before anything is read)."""
    if not isinstance(header.get("body_names"), list):
        raise RolloutRuleError("header 'body_names' must be a list")
    rays = header.get("rays") or {}
    if not isinstance(rays, dict):
        raise RolloutRuleError("header 'rays' must be an object")
    return {
        "E": check_dimension(header, "episodes", 1),
        "F": check_dimension(header, "steps", 1) + 1,
        "N": check_dimension(header, "num_robots", 1),
        "M": check_dimension(header, "num_goals", 1),
        "K": check_dimension(header, "num_levels", 1),
        "L": check_dimension(header, "num_levels", 1) - 1,
        "Q": check_dimension(header, "nq"),
        "C": check_dimension(header, "nmocap"),
        "Y": len(header["body_names"]),
        "R": check_dimension(rays, "num_rays") if rays else 0,
    }


def _schema(header: dict) -> dict[str, tuple[str, tuple[str | int, ...]]]:
    """The arrays a rollout with this header holds: ARRAY_SCHEMA, plus the rays with them."""
    schema = dict(ARRAY_SCHEMA)
    if header.get("rays"):
        schema.update(OPTIONAL_ARRAYS)
    return schema


def expected_shape(name: str, header: dict) -> tuple[int, ...]:
    """The shape ARRAY_SCHEMA gives array `name` under `header`'s dimensions."""
    dims = _dims(header)
    return tuple(dims[d] if isinstance(d, str) else d for d in _schema(header)[name][1])


def write_rollout(path: str | Path, rollout: Rollout) -> Path:
    """Write `rollout` to `path` atomically (a temporary file, then os.replace).

    Raises:
        UserError: the path's directory is missing or unwritable.
        ValueError: an array is missing or has the wrong shape (a programming error).
    """
    path = Path(path)
    header = dict(rollout.header, format=FORMAT, version=VERSION)
    schema = _schema(header)
    for name in schema:
        if name not in rollout.arrays:
            raise ValueError(f"rollout array {name!r} is missing")
        shape = expected_shape(name, header)
        if rollout.arrays[name].shape != shape:
            raise ValueError(
                f"rollout array {name!r} has shape {rollout.arrays[name].shape}, expected {shape}"
            )
    header["arrays"] = {
        name: {"dtype": dtype, "shape": list(expected_shape(name, header))}
        for name, (dtype, _) in schema.items()
    }
    header["assets"] = sorted(rollout.assets)
    parent = path.resolve().parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise UserError(f"{path}: cannot write there (missing or read-only directory)")

    def write(stream) -> None:
        with zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(HEADER_MEMBER, json.dumps(header, indent=1))
            zf.writestr(SCENE_MEMBER, rollout.scene_xml)
            for name, data in sorted(rollout.assets.items()):
                zf.writestr(ASSET_PREFIX + name, data)
            for name, (dtype, _) in schema.items():
                buffer = io.BytesIO()
                np.lib.format.write_array(
                    buffer,
                    np.ascontiguousarray(rollout.arrays[name], dtype=dtype),
                    allow_pickle=False,
                )
                zf.writestr(ARRAY_PREFIX + name + ".npy", buffer.getvalue())

    atomic_write(path, write)
    return path


def _refuse(path: Path, problem: str) -> RolloutError:
    return RolloutError(
        f"{path}: {problem}; expected a {FORMAT} file (version {VERSION}) "
        f"written by `mh-mujoco rollout`"
    )


def read_rollout(path: str | Path, *, max_mib: float = DEFAULT_MAX_MIB) -> Rollout:
    """Read and validate a rollout file, trusting nothing in it (docs/FORMATS.md).

    Only the members the format lists are read; each is refused before it is decompressed
    when its declared size is not what the header's shapes imply, and the whole when it would
    expand to more than `max_mib` MiB. The scene may reference only the file's own assets.

    Raises:
        RolloutError: the file is missing, not a zip (truncated), fails a CRC check, is not a
            rollout, has another version, breaks a rule above, or its arrays do not match the
            header.
    """
    path = Path(path)
    if not path.is_file():
        raise RolloutError(f"{path}: no such rollout file (write one with `mh-mujoco rollout`)")
    try:
        zf = zipfile.ZipFile(path)
    except Exception as exc:  # a crafted central directory: BadZipFile, struct, version errors
        raise _refuse(path, f"not a readable zip archive, truncated or corrupt ({exc})") from None
    try:
        with zf:
            header, arrays, scene_xml, assets = _read_members(path, zf, max_mib)
    except RolloutRuleError as exc:
        raise _refuse(path, str(exc)) from None
    return Rollout(header=header, arrays=arrays, scene_xml=scene_xml, assets=assets, path=path)


def _read_members(path: Path, zf: zipfile.ZipFile, max_mib: float):
    infos = member_infos(zf)
    if HEADER_MEMBER not in infos:
        raise RolloutRuleError(f"no {HEADER_MEMBER} member (a foreign zip)")
    try:
        header = json.loads(read_member(zf, infos[HEADER_MEMBER], MAX_HEADER_BYTES))
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise RolloutRuleError(f"unreadable {HEADER_MEMBER} ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise RolloutRuleError("the header's format is not " + repr(FORMAT))
    version = header.get("version")
    if version != VERSION:
        raise RolloutError(
            f"{path}: rollout format version {version!r} is not supported; "
            f"this mh_mujoco reads version {VERSION} (re-record it)"
        )
    missing = [key for key in HEADER_KEYS if key not in header]
    if missing:
        raise RolloutRuleError(f"header lacks {', '.join(missing)}")
    shapes = {name: expected_shape(name, header) for name in _schema(header)}
    check_header_values(header)
    asset_names = check_asset_names(header["assets"])
    wanted = [SCENE_MEMBER] + [ASSET_PREFIX + name for name in asset_names]
    wanted += [ARRAY_PREFIX + name + ".npy" for name in shapes]
    absent = [member for member in wanted if member not in infos]
    if absent:
        raise RolloutRuleError(f"member {absent[0]!r} is missing")
    total = sum(array_bytes(dtype, shapes[name]) for name, (dtype, _) in _schema(header).items())
    total += sum(infos[member].file_size for member in wanted[: 1 + len(asset_names)])
    if total > max_mib * 2**20:
        raise RolloutRuleError(
            f"it would expand to {total / 2**20:,.1f} MiB, over the limit of {max_mib:g} MiB "
            "(raise it with --max-rollout-mib)"
        )
    for name, (dtype, _) in _schema(header).items():
        check_array_member(infos[ARRAY_PREFIX + name + ".npy"], dtype, shapes[name])
    scene_xml = check_scene(read_member(zf, infos[SCENE_MEMBER], MAX_SCENE_BYTES), set(asset_names))
    assets = {
        name: read_member(zf, infos[ASSET_PREFIX + name], int(max_mib * 2**20))
        for name in asset_names
    }
    arrays = {
        name: read_array(zf, infos[ARRAY_PREFIX + name + ".npy"], dtype, shapes[name])
        for name, (dtype, _) in _schema(header).items()
    }
    return header, arrays, scene_xml, assets


class RolloutRecorder:
    """Records the episodes `mh_mujoco.evaluate.run_episodes` plays on a HierarchyEnv.

    Use `recorder.wrap(policy)` as the policy (its reset records frame 0) and `recorder.on_step`
    as the `on_step` callback; then `recorder.rollout(...)`. Frame t >= 1 is the state after
    real step t, with the subgoals that step pursued and the reward of every level's latest
    step; frame 0 is the state after reset (its subgoals are those of frame 1). Episode e is
    env e % B of round e // B, as in run_episodes.
    """

    def __init__(self, env, episodes: int, on_round=None):
        """Args: env: the HierarchyEnv; episodes: E to keep; on_round: called (recorder, round)
        when a round of B episodes ends (to render video as it goes)."""
        self.env, self.episodes, self.on_round = env, episodes, on_round
        self._rounds: list[dict[str, Any]] = []
        self._pending_rewards = np.zeros((env.num_envs, env.num_levels, env.num_robots), np.float32)
        self._pending_acted = np.zeros((env.num_envs, env.num_levels), bool)

    def wrap(self, policy):
        """A policy that records frame 0 after each reset, then delegates to `policy`."""
        recorder = self

        class _Recording:
            def reset(self, env) -> None:
                recorder._begin_round()
                policy.reset(env)

            def act(self, env):
                return policy.act(env)

        return _Recording()

    def _capture(self, rewards: np.ndarray, acted: np.ndarray) -> None:
        env = self.env
        levels = env.num_levels - 1
        frame = {
            "qpos": env.real.qpos.copy(),
            "mocap_pos": env.real.mocap_pos.copy(),
            "robot_xy": env.real.positions().copy(),
            "abstract_xy": np.stack([a.positions for a in env.abstract], 1)
            if levels
            else np.zeros((env.num_envs, 0, env.num_robots, 2)),
            "subgoals": np.stack(env.subgoals, 1)
            if levels
            else np.zeros((env.num_envs, 0, env.num_robots, 2)),
            "rewards": rewards.copy(),
            "acted": acted.copy(),
        }
        robot, obstacle = env.real.contacts()
        frame["robot_contacts"], frame["obstacle_contacts"] = robot, obstacle
        if 0 in env.sensing_levels:
            readings = env.ray_readings(0)
            headings = env.real.headings() if env.scene.robot.free_joint else None
            frame["rays"] = readings.copy()
            frame["ray_ends"] = ray_ends(
                env.real.positions(), readings, env.task.sensing.max_range, headings
            )
        for key, value in frame.items():
            self._rounds[-1][key].append(value)

    def _begin_round(self) -> None:
        keys = (
            "qpos",
            "mocap_pos",
            "robot_xy",
            "abstract_xy",
            "subgoals",
            "rewards",
            "acted",
            "robot_contacts",
            "obstacle_contacts",
        )
        if 0 in self.env.sensing_levels:
            keys += ("rays", "ray_ends")
        self._rounds.append({key: [] for key in keys} | {"goals": self.env.goals.copy()})
        self._pending_rewards[:] = 0
        self._pending_acted[:] = False
        self._capture(self._pending_rewards, self._pending_acted)

    def on_step(self, env, step) -> None:
        """The run_episodes callback: after each level step (env, LevelStep)."""
        self._pending_rewards[:, step.level] = step.reward
        self._pending_acted[:, step.level] = True
        if step.level == 0:
            self._capture(self._pending_rewards, self._pending_acted)
            self._pending_acted[:] = False
            rounds = self._rounds[-1]
            if len(rounds["subgoals"]) == 2:  # frame 0 shows the subgoals of the first step
                rounds["subgoals"][0] = rounds["subgoals"][1].copy()
        if step.episode_end:
            self._rounds[-1]["episode"] = {k: np.asarray(v).copy() for k, v in step.episode.items()}
            if self.on_round is not None:
                self.on_round(self, len(self._rounds) - 1)

    def round_arrays(self, round_index: int) -> dict[str, np.ndarray]:
        """(B, F, ...) per-frame arrays of one round (qpos, mocap_pos, robot_xy, abstract_xy, ...)."""
        return {
            key: np.stack(value, 1)
            for key, value in self._rounds[round_index].items()
            if key not in ("goals", "episode")
        }

    def rollout(self, *, policy: str, seed: int) -> Rollout:
        """The recorded episodes as a Rollout (poses by mj_kinematics of the recorded qpos)."""
        import mujoco

        env, scene = self.env, self.env.scene
        parts = [self.round_arrays(r) for r in range(len(self._rounds))]
        arrays = {key: np.concatenate([p[key] for p in parts])[: self.episodes] for key in parts[0]}
        arrays["goals"] = np.concatenate([r["goals"] for r in self._rounds])[: self.episodes]
        episode = {
            key: np.concatenate([r["episode"][key] for r in self._rounds])[: self.episodes]
            for key in self._rounds[0]["episode"]
        }
        for key in ("success", "collisions", "obstacle_hits"):
            arrays[key] = episode[key]
        arrays["episode_return"], arrays["episode_coverage"] = (
            episode["return"],
            episode["coverage"],
        )
        gaps = np.linalg.norm(
            arrays["robot_xy"][:, :, :, None] - arrays["goals"][:, None, None], axis=-1
        )
        arrays["covered"] = gaps.min(axis=2) <= env.task.success_radius
        arrays["coverage"] = arrays["covered"].mean(axis=-1)
        model = scene.model
        data = mujoco.MjData(model)
        e, f = arrays["qpos"].shape[:2]
        body_pos = np.zeros((e, f, model.nbody, 3), np.float32)
        body_quat = np.zeros((e, f, model.nbody, 4), np.float32)
        for i in range(e):
            for t in range(f):
                data.qpos[:] = arrays["qpos"][i, t]
                data.mocap_pos[:] = arrays["mocap_pos"][i, t]
                mujoco.mj_kinematics(model, data)
                body_pos[i, t], body_quat[i, t] = data.xpos, data.xquat
        arrays["body_pos"], arrays["body_quat"] = body_pos, body_quat
        task = env.task
        robots = [int(model.body(f"robot{i}/base").id) for i in range(env.num_robots)]
        # fmt: off
        header = {
            "format": FORMAT, "version": VERSION, "task": task.name, "task_spec": task.to_dict(),
            "policy": policy, "seed": seed, "episodes": e, "steps": f - 1,
            "num_robots": env.num_robots, "num_goals": env.num_goals,
            "num_levels": env.num_levels, "horizons": list(env.horizons),
            "control_dt": task.control_dt, "success_radius": task.success_radius,
            "bounds": env.arena.bounds.tolist(), "robot_radius": scene.robot.radius,
            "robot_kind": task.robot, "robot_bodies": robots,
            "goal_bodies": [int(model.body(f"goal{j}").id) for j in range(env.num_goals)],
            "body_names": [model.body(b).name for b in range(model.nbody)],
            "nq": int(model.nq), "nmocap": int(model.nmocap), "arrays": {}, "assets": [],
        }
        # fmt: on
        if 0 in env.sensing_levels:
            header["rays"] = {
                "num_rays": task.sensing.num_rays,
                "max_range": task.sensing.max_range,
                "height": float(env.rays.height),
                "see_robots": task.sensing.see_robots,
            }
        return Rollout(header=header, arrays=arrays, scene_xml=scene.xml, assets=dict(scene.assets))
