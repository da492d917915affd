"""The disk: strict, bounded YAML in; atomic, fsync'd writes out.

Task files and robot data files are read by :func:`read_yaml` (at most 10 MiB of UTF-8,
100,000 values after alias expansion, 32 levels deep, no duplicate keys); images, reports and
study results are written by :func:`write_atomic` (a temporary file in the same folder,
flushed to the disk, then renamed over the target), so that a full disk is an error and a
reader never sees half a file.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import yaml

from .exceptions import RobotPlacementError, TaskError

MAX_YAML_BYTES = 10 * 2**20  # a task or robot data file is at most 10 MiB
MAX_YAML_NODES = 100_000  # values a file may expand to, every alias counted in full (~7000 poses)
MAX_YAML_DEPTH = 32  # nesting of lists and mappings (a task file needs 4)

_YAML_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when PyYAML has it


class _YamlLimit(yaml.YAMLError):
    """A YAML text beyond the bounds of :func:`read_yaml`."""


class _StrictLoader(_YAML_BASE):
    """The safe loader that refuses duplicate keys and reports the line of a value that fails to construct."""

    def construct_object(self, node, deep=False):
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, OverflowError) as e:  # e.g. the timestamp 2001-13-45, an int of 5000 digits
            kind = node.tag.rsplit(":", 1)[-1]
            raise yaml.constructor.ConstructorError(
                None, None, f"{str(node.value)[:40]!r} is not a valid {kind} ({e})", node.start_mark
            ) from None

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # `<<: *defaults` may be overridden
                    continue
                key = self.construct_object(key_node)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: the base class reports it
                    continue
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        None,
                        None,
                        f"duplicate key {key!r} (first at line {first}); a key may appear once, remove one",
                        key_node.start_mark,
                    )
                seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def _check_yaml_events(text: str) -> None:
    """Bound what a YAML text expands to before it is composed (alias bombs, deep nesting).

    Counts every scalar and collection, an alias as the full size of what it
    refers to, and the nesting depth, from the parser's events (no tree is built).
    """
    sizes: dict[str, int] = {}  # anchor -> expanded size
    stack: list[list] = []  # open collections: [anchor, size]
    for event in yaml.parse(text, Loader=_YAML_BASE):
        if isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
            if len(stack) > MAX_YAML_DEPTH:
                raise _YamlLimit(
                    f"lists and mappings are nested more than {MAX_YAML_DEPTH} deep at line "
                    f"{event.start_mark.line + 1}; a task file needs 4 levels"
                )
            continue
        if isinstance(event, yaml.CollectionEndEvent):
            anchor, size = stack.pop()
        elif isinstance(event, yaml.ScalarEvent):
            anchor, size = event.anchor, 1
        elif isinstance(event, yaml.AliasEvent):
            if any(open_anchor == event.anchor for open_anchor, _ in stack):
                raise _YamlLimit(
                    f"the alias *{event.anchor} at line {event.start_mark.line + 1} refers to a list or mapping "
                    "that contains it (a recursive structure); write the values out"
                )
            anchor, size = None, sizes.get(event.anchor, 1)
        else:  # stream and document start and end
            continue
        if anchor is not None:
            sizes[anchor] = size
        total = stack[-1][1] + size if stack else size
        if total > MAX_YAML_NODES:
            raise _YamlLimit(
                f"it expands to more than {MAX_YAML_NODES} values (by line {event.start_mark.line + 1}; "
                "aliases count in full, e.g. a 'billion laughs' bomb); split the task or write fewer values"
            )
        if stack:
            stack[-1][1] = total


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
    try:
        _check_yaml_events(text)
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a safe loader
    except _YamlLimit as e:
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
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write_durable(tmp, data)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
