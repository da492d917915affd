"""The YAML rules of :func:`.files.read_yaml`: PyYAML's safe loader, strict (no duplicate keys) and bounded.

Imported by :func:`.files.read_yaml` when it first reads a file, so that ``import robot_placement`` does not
load PyYAML.
"""

from __future__ import annotations

import yaml

MAX_YAML_NODES = 100_000  # values a file may expand to, every alias counted in full (~7000 poses)
MAX_YAML_DEPTH = 32  # nesting of lists and mappings (a task file needs 4)

YAML_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's parser when PyYAML has it


class YamlLimit(yaml.YAMLError):
    """A YAML text beyond the bounds of :func:`read_yaml`."""


class StrictLoader(YAML_BASE):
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


def check_yaml_events(text: str) -> None:
    """Bound what a YAML text expands to before it is composed (alias bombs, deep nesting).

    Counts every scalar and collection, an alias as the full size of what it
    refers to, and the nesting depth, from the parser's events (no tree is built).
    """
    sizes: dict[str, int] = {}  # anchor -> expanded size
    stack: list[list] = []  # open collections: [anchor, size]
    for event in yaml.parse(text, Loader=YAML_BASE):
        if isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
            if len(stack) > MAX_YAML_DEPTH:
                raise YamlLimit(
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
                raise YamlLimit(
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
            raise YamlLimit(
                f"it expands to more than {MAX_YAML_NODES} values (by line {event.start_mark.line + 1}; "
                "aliases count in full, e.g. a 'billion laughs' bomb); split the task or write fewer values"
            )
        if stack:
            stack[-1][1] = total


def load_strict(text: str):
    """The YAML text's value, after :func:`check_yaml_events` bounded it, through :class:`StrictLoader`.

    Raises:
        YamlLimit: beyond the bounds; yaml.YAMLError: not valid YAML (a duplicate key, a value that fails).
    """
    check_yaml_events(text)
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 - a safe loader
