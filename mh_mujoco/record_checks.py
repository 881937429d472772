"""The rules a rollout file meets before anything in it is decompressed or compiled.

Rollout files are shared: one may come from a stranger. So a reader never trusts what the
archive says it holds. It reads only the members the format lists, each bounded by the size its
header implies before a byte is decompressed; it caps the total; it parses each `.npy` header
and compares it with the shape the header implies before allocating the array; and it compiles
the embedded MJCF only when every file that the MJCF names is one of the archive's own assets
(no `<include>`, no path outside the archive, no element that reads from disk or multiplies the
model). The rules are written in docs/FORMATS.md, "Validation on read".
"""

from __future__ import annotations

import math
import re
import struct
import tokenize
import xml.etree.ElementTree as ET
import zipfile
import zlib

import numpy as np

DEFAULT_MAX_MIB = 512
"""Default cap on a rollout's expanded size (arrays + scene + assets), in MiB: about 15 times
a 1,000-episode rollout of the paper tasks. `render`/`view` raise it with --max-rollout-mib."""
MAX_HEADER_BYTES = 1 << 20
MAX_SCENE_BYTES = 16 << 20
MAX_DIMENSION = 1 << 31
"""No header dimension (episodes, steps, robots, nq, ...) may exceed this."""
NPY_PREAMBLE_MAX = 12 + 65535
"""The most bytes a `.npy` header takes before its data (magic, version, length, dict)."""

FILE_ATTRIBUTES = frozenset(
    ("file", "fileback", "filedown", "filefront", "fileleft", "fileright", "fileup")
)
"""MJCF attributes that name a file (mesh, texture, hfield, skin, model assets)."""
DIRECTORY_ATTRIBUTES = frozenset(("meshdir", "texturedir", "assetdir"))
REFUSED_ELEMENTS = frozenset(
    (
        "include",  # reads another MJCF file from disk
        "plugin",  # native code that may read files
        "extension",
        "instance",
        "replicate",  # multiplies the model: a compile-time bomb
        "composite",
        "flexcomp",
        "flex",
        "skin",
        "hfield",
    )
)
"""Elements a composed scene never has and a crafted one could abuse."""
ASSET_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,199}")
"""An asset member's name: a plain file name, no directory, no '..'."""
MAX_TEXTURE_SIDE = 8192
MAX_SIZE_MEMORY = 1 << 30


class RolloutRuleError(Exception):
    """One broken rule; the reader turns it into a RolloutError naming the file."""


def member_infos(zf: zipfile.ZipFile) -> dict[str, zipfile.ZipInfo]:
    """name -> ZipInfo of every member; a name given twice is refused (which one is read?)."""
    infos: dict[str, zipfile.ZipInfo] = {}
    for info in zf.infolist():
        if info.filename in infos:
            raise RolloutRuleError(f"member {info.filename!r} appears twice")
        infos[info.filename] = info
    return infos


def _open_errors():
    """What zipfile raises on a member whose local header or data is damaged."""
    return (
        zipfile.BadZipFile,
        zlib.error,
        EOFError,
        OSError,
        NotImplementedError,
        RuntimeError,
        ValueError,
        struct.error,
        OverflowError,
    )


def read_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, limit: int) -> bytes:
    """The member's bytes, refused before decompression when it declares more than `limit`;
    the declared size bounds what is decompressed, and the CRC is checked at its end."""
    if info.file_size > limit:
        raise RolloutRuleError(
            f"member {info.filename!r} expands to {info.file_size:,} bytes, over its "
            f"limit of {limit:,}"
        )
    try:
        with zf.open(info) as stream:
            data = stream.read(limit + 1)
    except _open_errors() as exc:
        raise RolloutRuleError(
            f"corrupt member {info.filename!r} ({type(exc).__name__}: {exc})"
        ) from None
    if len(data) != info.file_size:
        raise RolloutRuleError(f"member {info.filename!r} does not hold its declared size")
    return data


def array_bytes(dtype: str, shape: tuple[int, ...]) -> int:
    """Bytes of an array's data (Python ints: no overflow however large the shape)."""
    return math.prod(shape) * np.dtype(dtype).itemsize


def check_array_member(info: zipfile.ZipInfo, dtype: str, shape: tuple[int, ...]) -> None:
    """Refuse a member whose declared size cannot be a `.npy` of `dtype` and `shape`."""
    data = array_bytes(dtype, shape)
    if not data <= info.file_size - 10 <= data + NPY_PREAMBLE_MAX:
        raise RolloutRuleError(
            f"member {info.filename!r} declares {info.file_size:,} bytes, but a {dtype} "
            f"array of shape {list(shape)} takes {data:,} bytes and a header"
        )


def read_array(
    zf: zipfile.ZipFile, info: zipfile.ZipInfo, dtype: str, shape: tuple[int, ...]
) -> np.ndarray:
    """Read a `.npy` member: its header must say `dtype` and `shape` (C order) before the array
    is allocated; then exactly its bytes are read into it and the CRC checked."""
    check_array_member(info, dtype, shape)
    try:
        with zf.open(info) as stream:
            version = np.lib.format.read_magic(stream)
            if version == (1, 0):
                found_shape, fortran, found_dtype = np.lib.format.read_array_header_1_0(stream)
            elif version in ((2, 0), (3, 0)):
                found_shape, fortran, found_dtype = np.lib.format.read_array_header_2_0(stream)
            else:
                raise RolloutRuleError(f"member {info.filename!r} has npy version {version}")
            if tuple(found_shape) != tuple(shape) or found_dtype != np.dtype(dtype) or fortran:
                raise RolloutRuleError(
                    f"array member {info.filename!r} is {found_dtype}{list(found_shape)}"
                    f"{' (Fortran order)' if fortran else ''}, the header says {dtype}{list(shape)}"
                )
            array = np.empty(shape, dtype=dtype)
            view = memoryview(array.reshape(-1).view(np.uint8))
            filled = 0
            while filled < len(view):
                chunk = stream.read(min(1 << 22, len(view) - filled))
                if not chunk:
                    break
                view[filled : filled + len(chunk)] = chunk
                filled += len(chunk)
            if filled != len(view) or stream.read(1):
                raise RolloutRuleError(f"array member {info.filename!r} has the wrong length")
    except RolloutRuleError:
        raise
    except (ValueError, SyntaxError, TypeError, tokenize.TokenError) as exc:  # a bad npy header
        raise RolloutRuleError(f"unreadable array member {info.filename!r} ({exc})") from None
    except _open_errors() as exc:
        raise RolloutRuleError(
            f"corrupt member {info.filename!r} ({type(exc).__name__}: {exc})"
        ) from None
    return array


def check_dimension(header: dict, key: str, minimum: int = 0) -> int:
    """header[key] as an int in [minimum, MAX_DIMENSION]."""
    value = header.get(key)
    if isinstance(value, bool) or not isinstance(value, int):
        raise RolloutRuleError(f"header {key!r} must be an integer, got {value!r}")
    if not minimum <= value <= MAX_DIMENSION:
        raise RolloutRuleError(f"header {key!r} = {value} is out of range [{minimum}, 2^31]")
    return value


def _number(header: dict, key: str) -> float:
    value = header.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RolloutRuleError(f"header {key!r} must be a finite number, got {value!r}")
    if value <= 0:
        raise RolloutRuleError(f"header {key!r} must be > 0, got {value!r}")
    return float(value)


def _ids(header: dict, key: str, count: int, bodies: int) -> None:
    ids = header.get(key)
    if (
        not isinstance(ids, list)
        or len(ids) != count
        or not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i < bodies for i in ids)
    ):
        raise RolloutRuleError(f"header {key!r} must be {count} body ids in [0, {bodies})")


def check_header_values(header: dict) -> None:
    """The header's non-shape values that renderers and viewers use: numbers that are numbers,
    body ids inside the model, names that are text."""
    names = header["body_names"]
    if not all(isinstance(name, str) for name in names):
        raise RolloutRuleError("header 'body_names' must be a list of text")
    for key in ("control_dt", "success_radius", "robot_radius"):
        _number(header, key)
    bounds = header.get("bounds")
    try:
        array = np.asarray(bounds, dtype=np.float64)
    except (TypeError, ValueError):
        array = np.zeros(0)
    if array.shape != (2, 2) or not np.isfinite(array).all() or (array[1] <= array[0]).any():
        raise RolloutRuleError(
            f"header 'bounds' must be [[xmin, ymin], [xmax, ymax]], got {bounds!r}"
        )
    _ids(header, "robot_bodies", header["num_robots"], len(names))
    _ids(header, "goal_bodies", header["num_goals"], len(names))
    horizons = header.get("horizons")
    if (
        not isinstance(horizons, list)
        or len(horizons) != header["num_levels"]
        or not all(isinstance(h, int) and not isinstance(h, bool) and h >= 1 for h in horizons)
    ):
        raise RolloutRuleError(f"header 'horizons' must be {header['num_levels']} integers >= 1")
    rays = header.get("rays")
    if rays:
        for key in ("max_range", "height"):
            if key in rays:
                _number(rays, key)


def check_asset_names(names) -> list[str]:
    """The header's asset list: plain file names, each once."""
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise RolloutRuleError("header 'assets' must be a list of file names")
    for name in names:
        if not ASSET_NAME.fullmatch(name) or ".." in name:
            raise RolloutRuleError(
                f"asset name {name!r} is not a plain file name (letters, digits, '._-')"
            )
    if len(set(names)) != len(names):
        raise RolloutRuleError("header 'assets' names a file twice")
    return names


def _memory_bytes(text: str) -> float:
    match = re.fullmatch(r"\s*(\d+)\s*([KMGTP]?)\s*", text)
    if not match:
        return math.inf
    return int(match.group(1)) * 1024 ** "_KMGTP".index(match.group(2) or "_")


def check_scene(data: bytes, assets: set[str]) -> str:
    """The scene's MJCF text when it reads no file but the archive's `assets` and has no
    element or size that could read the disk or exhaust memory."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RolloutRuleError(f"scene.xml is not UTF-8 ({exc})") from None
    if "<!DOCTYPE" in text.upper() or "<!ENTITY" in text.upper():
        raise RolloutRuleError("scene.xml declares a DOCTYPE or entities; MJCF needs neither")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RolloutRuleError(f"scene.xml is not well-formed XML ({exc})") from None
    if root.tag != "mujoco":
        raise RolloutRuleError(f"scene.xml's root element is <{root.tag}>, expected <mujoco>")
    for element in root.iter():
        tag = element.tag if isinstance(element.tag, str) else ""
        if tag in REFUSED_ELEMENTS:
            raise RolloutRuleError(
                f"scene.xml has <{tag}>; a rollout's scene may not read files or multiply "
                "elements (docs/FORMATS.md)"
            )
        for attribute, value in element.attrib.items():
            if attribute in DIRECTORY_ATTRIBUTES:
                raise RolloutRuleError(
                    f"scene.xml sets <{tag} {attribute}>; a rollout's assets are its own members"
                )
            if attribute in FILE_ATTRIBUTES and value not in assets:
                raise RolloutRuleError(
                    f"scene.xml's <{tag} {attribute}={value!r}> is not one of the file's own "
                    "assets; a rollout may reference only the assets/ it holds"
                )
        if tag == "texture":
            for side in ("width", "height"):
                try:
                    size = int(element.get(side, "0"))
                except ValueError:
                    raise RolloutRuleError(
                        f"scene.xml's texture {side} is not an integer"
                    ) from None
                if not 0 <= size <= MAX_TEXTURE_SIDE:
                    raise RolloutRuleError(
                        f"scene.xml's texture {side}={size} is over {MAX_TEXTURE_SIDE}"
                    )
        if tag == "size":
            for attribute in ("memory", "nstack", "njmax", "nconmax"):
                value = element.get(attribute)
                if value is not None and _memory_bytes(value) > MAX_SIZE_MEMORY:
                    raise RolloutRuleError(
                        f"scene.xml's <size {attribute}={value!r}> asks for over 1 GiB"
                    )
    return text


def read_bounded(zf: zipfile.ZipFile, name: str, limit: int) -> bytes | None:
    """A member's bytes (or None when absent) without trusting its size: for cheap probes."""
    try:
        info = zf.getinfo(name)
    except KeyError:
        return None
    return read_member(zf, info, limit)
