"""The disk: strict, bounded YAML in; atomic, fsync'd writes out.

Task files and robot data files are read by :func:`read_yaml` (at most 10 MiB of UTF-8,
100,000 values after alias expansion, 32 levels deep, no duplicate keys); images, reports and
study results are written by :func:`write_atomic` (a temporary file in the same folder,
flushed to the disk, then renamed over the target), so that a full disk is an error and a
reader never sees half a file.
"""

from __future__ import annotations

import os
from pathlib import Path

from .exceptions import RobotPlacementError, TaskError

MAX_YAML_BYTES = 10 * 2**20  # a task or robot data file is at most 10 MiB


def read_bytes(path: Path, limit: int, what: str, error: type[RobotPlacementError]) -> bytes:
    """At most ``limit`` bytes of the file at ``path``; ``error`` naming ``what`` when it cannot be read."""
    try:
        with open(path, "rb") as f:
            return f.read(limit)
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror or e}; check the path") from None


def read_yaml(path: str | Path, what: str = "task file", error: type[RobotPlacementError] = TaskError):
    """The YAML file at ``path``, bounded and strict: at most 10 MiB of UTF-8, at most
    100,000 values after alias expansion, at most 32 levels deep, no duplicate keys.

    Args:
        what: how messages name the file (``"task file"``, ``"robot data file"``).
        error: the exception raised for every problem.
    """
    path = Path(path)
    raw = read_bytes(path, MAX_YAML_BYTES + 1, what, error)
    if len(raw) > MAX_YAML_BYTES:
        raise error(f"{what} {path} is larger than {MAX_YAML_BYTES // 2**20} MiB; a {what} is a short YAML text")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        raise error(
            f"{what} {path} is not UTF-8 text (byte 0x{raw[e.start]:02x} at line {line}); save it as UTF-8"
        ) from None
    import yaml  # here, not at the top: PyYAML costs a tenth of `import robot_placement`

    from .strict_yaml import YamlLimit, load_strict

    try:
        return load_strict(text)
    except YamlLimit as e:
        raise error(f"{what} {path} is refused: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or str(e)
        context = getattr(e, "context", None)  # e.g. "expected a single document in the stream"
        problem = f"{context}, {problem}" if context else problem
        raise error(f"{what} {path} is not valid YAML{at}: {problem}") from None


def write_durable(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path``, flushed and fsync'd before returning.

    In place (a device such as /dev/full or a named pipe stays what it is), so that a full disk
    is an error here and not a silently short file later.

    Raises:
        OSError: the path is not writable or the disk is full (callers turn it into their error).
    """
    raw = data if isinstance(data, bytes) else data.encode("utf-8")
    with open(path, "wb") as f:
        f.write(raw)
        f.flush()
        os.fsync(f.fileno())


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write ``data`` (text as UTF-8, or bytes) to ``path`` atomically and durably.

    Through a temporary file in the same folder (:func:`write_durable`), then ``os.replace``d over
    ``path``, so that a reader sees the old file or the new one, never half of one; the temporary
    file is removed on failure.

    Raises:
        OSError: the folder is not writable or the disk is full (callers turn it into their error).
    """
    path = Path(path)
    import uuid  # here: `import robot_placement` does not write files

    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write_durable(tmp, data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
