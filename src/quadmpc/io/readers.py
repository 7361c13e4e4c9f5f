"""Strict, bounded readers of the text data quadmpc is handed: YAML, TOML and JSON.

Scenario and campaign files, ``--set`` values and the records quadmpc reads back all go
through these readers, so that no input can crash, hang or exhaust memory:

* text must be UTF-8 (a UTF-8 byte-order mark is allowed); UTF-16/32 text, binary data and
  invalid bytes are refused, naming the offset of the first bad byte;
* a file holds at most :data:`MAX_FILE_BYTES`;
* data nest at most :data:`MAX_DEPTH` levels and hold at most :data:`MAX_NODES` values,
  counted *after* YAML aliases are expanded: an alias bomb ("billion laughs") is refused
  from one pass over its parser events, before any object is built from it;
* YAML is read with PyYAML's safe loader restricted to plain data — mappings, lists,
  strings, numbers, booleans and null, YAML 1.2 floats (``1e9``) included; a mapping with a
  repeated key is an error, as are tags that build anything else (``!!binary``, ``!!set``,
  ``!!python/…``); dates stay strings.

Every refusal is a :class:`MalformedError` whose message says what is wrong; callers add
where the text came from.
"""

from __future__ import annotations

import codecs
import json
import re
import tomllib
from pathlib import Path
from typing import Any, ClassVar

import yaml

MAX_FILE_BYTES = 4 * 1024 * 1024
"""Largest text file read (bytes)."""
MAX_DEPTH = 32
"""Deepest nesting of lists and mappings (the deepest preset nests 6 levels)."""
MAX_NODES = 200_000
"""Most values in one document, aliases expanded (the largest preset holds about 300)."""

_PLAIN_TAGS: set[str | None] = {
    f"tag:yaml.org,2002:{t}" for t in ("null", "bool", "int", "float", "str")
}
_PLAIN_TAGS |= {"tag:yaml.org,2002:seq", "tag:yaml.org,2002:map", None}
_LONG_NUMBER = "a number of more digits than can be read"
_BOMS = {
    codecs.BOM_UTF32_LE: "UTF-32",
    codecs.BOM_UTF32_BE: "UTF-32",
    codecs.BOM_UTF16_LE: "UTF-16",
    codecs.BOM_UTF16_BE: "UTF-16",
}


class MalformedError(ValueError):
    """Text that is not acceptable data; the message says why (without the source)."""


class _Loader(yaml.SafeLoader):
    """The safe loader for plain data: no dates, sets or binary; repeated keys refused."""

    yaml_constructors: ClassVar[dict[Any, Any]] = {
        tag: fn for tag, fn in yaml.SafeLoader.yaml_constructors.items() if tag in _PLAIN_TAGS
    }
    yaml_implicit_resolvers: ClassVar[dict[Any, Any]] = {
        first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """A mapping whose own keys are distinct (``<<`` merge keys may be overridden)."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                repeated = key in seen
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if repeated:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"found the key {key!r} twice",
                    key_node.start_mark,
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


# YAML 1.1 reads a float without a dot ("1e9") as a string; YAML 1.2 and users read a float.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)

_OPEN = (yaml.SequenceStartEvent, yaml.MappingStartEvent)
_CLOSE = (yaml.SequenceEndEvent, yaml.MappingEndEvent)


def _check_yaml_events(text: str) -> None:
    """Refuse YAML nesting deeper than :data:`MAX_DEPTH` or holding more than
    :data:`MAX_NODES` values once its aliases are expanded, from its parser events alone.

    Each open collection counts the values below it and its height; an anchor remembers the
    size and height of its node, so that an alias counts as the whole node it repeats.
    """
    stack: list[list[int]] = []  # per open collection: [values so far, height below]
    anchors: dict[str, tuple[int, int]] = {}
    pending: list[str | None] = []  # the anchor of each open collection

    def add(size: int, height: int) -> None:
        if len(stack) + height > MAX_DEPTH:
            raise MalformedError(f"nested deeper than {MAX_DEPTH} levels")
        if stack:
            stack[-1][0] += size
            stack[-1][1] = max(stack[-1][1], height + 1)
            if stack[-1][0] > MAX_NODES:
                raise MalformedError(f"more than {MAX_NODES} values (aliases expanded)")

    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, _OPEN):
            stack.append([1, 0])
            pending.append(event.anchor)
            if len(stack) > MAX_DEPTH:
                raise MalformedError(f"nested deeper than {MAX_DEPTH} levels")
        elif isinstance(event, _CLOSE):
            size, height = stack.pop()
            anchor = pending.pop()
            if anchor is not None:
                anchors[anchor] = (size, height)
            add(size, height)
        elif isinstance(event, yaml.ScalarEvent):
            if event.anchor is not None:
                anchors[event.anchor] = (1, 0)
            add(1, 0)
        elif isinstance(event, yaml.AliasEvent):
            if event.anchor not in anchors:  # undefined, or its node is still open: a cycle
                raise MalformedError(f"the alias *{event.anchor} refers to no finished node")
            add(*anchors[event.anchor])


def check_shape(data: Any) -> None:
    """Refuse data nesting deeper than :data:`MAX_DEPTH` or holding more than
    :data:`MAX_NODES` values (an iterative walk: no recursion, whatever the input)."""
    todo: list[tuple[Any, int]] = [(data, 0)]
    count = 0
    while todo:
        value, depth = todo.pop()
        count += 1
        if count > MAX_NODES:
            raise MalformedError(f"more than {MAX_NODES} values")
        if isinstance(value, dict | list | tuple):
            if depth >= MAX_DEPTH:
                raise MalformedError(f"nested deeper than {MAX_DEPTH} levels")
            children = value.values() if isinstance(value, dict) else value
            todo.extend((child, depth + 1) for child in children)


def load_yaml(text: str) -> Any:
    """Parse one YAML document as plain data (see the module docstring).

    Raises
    ------
    MalformedError
        Malformed YAML, a repeated key, a tag outside plain data, or data over the limits.
    """
    try:
        _check_yaml_events(text)
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no object tags
    except MalformedError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = "" if mark is None else f"line {mark.line + 1}, column {mark.column + 1}: "
        raise MalformedError(f"{where}{exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise MalformedError(" ".join(str(exc).split())) from None
    except ValueError:  # int() refuses more than sys.get_int_max_str_digits() digits
        raise MalformedError(_LONG_NUMBER) from None


def load_toml(text: str) -> dict[str, Any]:
    """Parse TOML (bounded like :func:`load_yaml`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MalformedError(str(exc)) from None
    except RecursionError:  # tomllib recurses into nested arrays and tables
        raise MalformedError(f"nested deeper than {MAX_DEPTH} levels") from None
    except ValueError:
        raise MalformedError(_LONG_NUMBER) from None
    check_shape(data)
    return data


def load_json(text: str) -> Any:
    """Parse strict JSON (bounded like :func:`load_yaml`)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MalformedError(str(exc)) from None
    except RecursionError:
        raise MalformedError(f"nested deeper than {MAX_DEPTH} levels") from None
    except ValueError:
        raise MalformedError(_LONG_NUMBER) from None
    check_shape(data)
    return data


def decode(raw: bytes) -> str:
    """``raw`` as UTF-8 text (a leading byte-order mark dropped), or :class:`MalformedError`."""
    for bom, name in _BOMS.items():
        if raw.startswith(bom):
            raise MalformedError(f"{name} text; save it as UTF-8")
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise MalformedError(
            f"binary data or UTF-16 text (a NUL byte at offset {nul}); expected UTF-8 text"
        )
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MalformedError(
            f"not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None


def read_text(path: Path, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of a file of at most ``limit`` bytes.

    Raises
    ------
    OSError
        The file cannot be read.
    MalformedError
        It is larger than ``limit`` or not UTF-8 text.
    """
    with open(path, "rb") as fh:
        raw = fh.read(limit + 1)
    if len(raw) > limit:
        raise MalformedError(f"larger than {limit} bytes")
    return decode(raw)


PARSERS = {".yaml": load_yaml, ".yml": load_yaml, ".toml": load_toml, ".json": load_json}
"""The parser of each file type, by suffix."""
