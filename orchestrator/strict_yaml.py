"""YAML as a scenario author means it: duplicate keys refused, ``1e-3`` a number.

PyYAML's safe loader follows YAML 1.1, where ``1e-3`` and ``1e9`` are strings (a
float needs a dot and a signed exponent) and a repeated key silently replaces the
first. :func:`load` reads them as YAML 1.2 does, and raises :class:`YamlError`
with the line of a repeated key. :func:`walk_problems` then finds what no schema
sees: keys that are not strings and numbers that are not finite.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from typing import Any

import yaml

MAX_DEPTH = 50  # deeper than any scenario needs; far below Python's recursion limit


class YamlError(ValueError):
    """Text that is not YAML, or YAML with a repeated key."""


class _Loader(yaml.SafeLoader):
    """The safe loader with YAML 1.2 floats and no duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node.start_mark.line + 1)
            except TypeError:  # an unhashable key (a list or mapping): reported by the walk
                continue
            if first != key_node.start_mark.line + 1:
                raise YamlError(f"key {key!r} is repeated (lines {first} and "
                                f"{key_node.start_mark.line + 1})")
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def load(text: str) -> Any:
    """Parse ``text``; raise :class:`YamlError` on bad YAML, a repeated key or deep nesting."""
    try:
        node = yaml.compose(text, Loader=_Loader)
        if _depth(node) > MAX_DEPTH:
            raise YamlError(f"nested more than {MAX_DEPTH} levels deep")
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except YamlError:
        raise
    except yaml.MarkedYAMLError as exc:
        where = exc.problem_mark or exc.context_mark
        at = f" (line {where.line + 1}, column {where.column + 1})" if where else ""
        raise YamlError(f"not valid YAML: {exc.context or ''} {exc.problem or ''}".rstrip()
                        + at) from None
    except (yaml.YAMLError, RecursionError) as exc:
        raise YamlError(f"not valid YAML: {' '.join(str(exc).split())}") from None


def _depth(node: yaml.Node | None) -> int:
    """Nesting depth of a composed node, without recursion."""
    deepest, todo = 0, [(node, 1)] if node is not None else []
    while todo:
        current, depth = todo.pop()
        deepest = max(deepest, depth)
        if depth > MAX_DEPTH:
            break
        if isinstance(current, yaml.MappingNode):
            todo += [(n, depth + 1) for pair in current.value for n in pair]
        elif isinstance(current, yaml.SequenceNode):
            todo += [(n, depth + 1) for n in current.value]
    return deepest


def walk_problems(data: Any, path: tuple[str, ...] = ()) -> Iterator[tuple[str, str]]:
    """(dotted key, message) for every non-string key and non-finite number in ``data``."""
    if isinstance(data, dict):
        for key, value in data.items():
            if not isinstance(key, str):
                yield ".".join(path), f"key {key!r} is not a string"
                continue
            yield from walk_problems(value, path + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            yield from walk_problems(value, path + (str(index),))
    elif isinstance(data, float) and not math.isfinite(data):
        yield ".".join(path), f"{data} is not a finite number"
