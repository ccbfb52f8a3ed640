"""A hardened YAML loader for config files: YAML 1.2 core-schema scalars, hard limits.

libyaml (or PyYAML's pure-Python parser where libyaml is missing) turns the text into
events; this module builds the Python objects from them itself, so that nothing is left to
PyYAML's YAML-1.1 constructor:

- **Text.** The input is strict UTF-8 (a UTF-8 byte-order mark is allowed); anything else,
  binary files included, is refused with the line and column of the first bad byte.
- **Limits.** At most :data:`MAX_BYTES` (1 MiB) of text, :data:`MAX_DEPTH` (32) levels of
  nested mappings and lists, :data:`MAX_ALIASES` alias uses and :data:`MAX_ALIAS_NODES`
  nodes copied by them (an "alias bomb", a billion laughs, is refused as it is read, in
  milliseconds, wherever it sits). An alias that refers to its own enclosing node
  (a recursive structure) is refused. An alias yields an independent copy.
- **One document**; duplicate mapping keys are an error naming the key and both lines;
  mapping keys are scalars; YAML 1.1 merge keys (``<<``) are refused.
- **Scalars (YAML 1.2 core schema).** A plain scalar is ``null`` (``null``, ``Null``,
  ``NULL``, ``~`` or empty), a bool (``true``/``false`` in those three spellings only:
  ``yes``, ``no``, ``on``, ``off`` are text), an integer (decimal without a leading zero,
  ``0o17`` octal, ``0x1F`` hexadecimal, at most :data:`MAX_INT_DIGITS` digits), a float
  (``1.5``, ``1e-4``, ``.5``, ``1.``, ``.inf``, ``-.inf``, ``.nan``), or else a string.
  YAML 1.1 leftovers are *strings*, so a numeric key refuses them as the wrong type:
  sexagesimal ``1:30`` (1.1 read 90), leading-zero ``010`` (1.1 read octal 8, 1.2's core
  schema decimal 10: ambiguous, so neither), and underscores ``1_000``. Quoted scalars are
  always strings.
- **Tags.** Only the core tags ``!!str``, ``!!int``, ``!!float``, ``!!bool``, ``!!null``,
  ``!!map``, ``!!seq`` (and the non-specific ``!``); ``!!python/...``, ``!!binary``,
  ``!!timestamp``, ``!!set`` and local tags are refused.

Every refusal is a :class:`YamlError` whose message gives the line and column and echoes at
most :data:`ECHO` characters of any value.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from fpijax._errors import YamlError, clip

MAX_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_ALIASES = 10_000
MAX_ALIAS_NODES = 100_000
MAX_INT_DIGITS = 400

# --- scalars (YAML 1.2 core schema) ---------------------------------------------------------

_NULL = frozenset(("", "~", "null", "Null", "NULL"))
_TRUE = frozenset(("true", "True", "TRUE"))
_FALSE = frozenset(("false", "False", "FALSE"))
_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)")
_LEADING_ZERO = re.compile(r"[-+]?0[0-9]+")
_OCT = re.compile(r"0o[0-7]+")
_HEX = re.compile(r"0x[0-9a-fA-F]+")
_FLOAT = re.compile(r"[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?")
_INF = re.compile(r"[-+]?\.(?:inf|Inf|INF)")
_NAN = re.compile(r"\.(?:nan|NaN|NAN)")

_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {f"{_TAG}{t}" for t in ("str", "int", "float", "bool", "null")}


def _integer(text: str, where: str) -> int:
    digits = len(text.lstrip("+-"))
    if digits > MAX_INT_DIGITS:
        raise YamlError(
            f"{where}: an integer of {digits} digits; allowed: at most {MAX_INT_DIGITS} "
            "digits (no config value needs more; write a float such as 1e30 instead)"
        )
    if _OCT.fullmatch(text):
        return int(text[2:], 8)
    if _HEX.fullmatch(text):
        return int(text[2:], 16)
    return int(text)


def resolve_plain(text: str, where: str = "value") -> Any:
    """A plain (unquoted, untagged) scalar → None, bool, int, float or str (YAML 1.2)."""
    if text in _NULL:
        return None
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.fullmatch(text) or _OCT.fullmatch(text) or _HEX.fullmatch(text):
        return _integer(text, where)
    if _LEADING_ZERO.fullmatch(text):
        return text  # YAML 1.1 octal, 1.2 decimal: ambiguous, so text (refused as a number)
    if _FLOAT.fullmatch(text):
        return float(text)
    if _INF.fullmatch(text):
        return float("-inf") if text.startswith("-") else float("inf")
    if _NAN.fullmatch(text):
        return float("nan")
    return text


def _tagged(tag: str, text: str, where: str) -> Any:
    if tag == f"{_TAG}str":
        return text
    value = resolve_plain(text, where)
    want = tag[len(_TAG) :]
    ok = {
        "null": value is None,
        "bool": isinstance(value, bool),
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, (int, float)) and not isinstance(value, bool),
    }[want]
    if not ok:
        raise YamlError(f"{where}: {clip(repr(text))} is not a valid !!{want}")
    return float(value) if want == "float" else value


def _where(event) -> str:
    mark = getattr(event, "start_mark", None)
    if mark is None:
        return "line ?"
    return f"line {mark.line + 1}, column {mark.column + 1}"


# --- text ------------------------------------------------------------------------------------


def decode(data: bytes) -> str:
    """Strict UTF-8 bytes → text (a leading byte-order mark dropped); YamlError otherwise."""
    if len(data) > MAX_BYTES:
        raise YamlError(
            f"larger than {MAX_BYTES // 1024} KiB ({len(data)} bytes or more); a config is "
            "a few kilobytes of YAML text"
        )
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise YamlError("UTF-16 text; allowed: UTF-8 text (save the file as UTF-8)")
    if b"\x00" in data:
        raise YamlError("a binary file (it holds NUL bytes); allowed: YAML text in UTF-8")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start]
        line = before.count(b"\n") + 1
        column = exc.start - (before.rfind(b"\n") + 1) + 1
        raise YamlError(
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at line {line}, column {column} "
            "is not valid UTF-8; allowed: UTF-8 text (save the file as UTF-8; Latin-1, "
            "UTF-16 and binary files are refused)"
        ) from None
    return text.removeprefix("\ufeff")


# --- events → objects ------------------------------------------------------------------------

_Parser = getattr(yaml, "CSafeLoader", None) or yaml.SafeLoader


def _yaml_problem(exc: yaml.YAMLError, text: str) -> str:
    if isinstance(exc, yaml.reader.ReaderError):
        before = text[: exc.position]
        line = before.count("\n") + 1
        column = exc.position - (before.rfind("\n") + 1) + 1
        char = exc.character if isinstance(exc.character, int) else ord(exc.character[:1] or "?")
        return (
            f"not valid YAML: character #x{char:04x} at line {line}, column {column}: {exc.reason}"
        )
    problem = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    text = clip(str(problem), 300)
    if context:
        text = f"{clip(str(context), 200)}: {text}"
    if mark is not None:
        text += f" (line {mark.line + 1}, column {mark.column + 1})"
    return f"not valid YAML: {text}"


class _Node:
    """A mapping or list under construction."""

    __slots__ = ("value", "anchor", "size", "height", "key", "key_line", "lines")

    def __init__(self, value, anchor):
        self.value = value
        self.anchor = anchor
        self.size = 1  # nodes in it, aliases expanded
        self.height = 1  # levels of nesting in it
        self.key = _NO_KEY  # a mapping's pending key
        self.key_line = 0
        self.lines: dict = {}  # a mapping's key → line


_NO_KEY = object()


def _copy(obj):
    """A deep copy of plain data (an alias's expansion; depth bounded by MAX_DEPTH)."""
    if isinstance(obj, dict):
        return {k: _copy(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_copy(v) for v in obj]
    return obj


def loads(text: str) -> Any:
    """Parse one YAML document into plain Python data under the rules of this module."""
    if len(text) > MAX_BYTES:  # characters; bytes are checked by decode
        raise YamlError(f"larger than {MAX_BYTES // 1024} KiB; a config is a few kilobytes")
    parser = _Parser(text)
    try:
        return _build(parser)
    except yaml.YAMLError as exc:
        raise YamlError(_yaml_problem(exc, text)) from None
    finally:
        parser.dispose()


def _build(parser) -> Any:
    stack: list[_Node] = []
    anchors: dict[str, tuple[Any, int, int]] = {}  # anchor → (object, size, height)
    open_anchors: set[str] = set()
    aliases = 0
    copied = 0
    documents = 0
    result = None

    def add(value, size, height, event):
        nonlocal result
        if not stack:
            result = value
            return
        node = stack[-1]
        node.size += size
        node.height = max(node.height, height + 1)
        if isinstance(node.value, list):
            node.value.append(value)
            return
        if node.key is _NO_KEY:
            if isinstance(value, (dict, list)):
                raise YamlError(
                    f"{_where(event)}: a mapping key must be a scalar, not a "
                    f"{'mapping' if isinstance(value, dict) else 'list'}"
                )
            if value == "<<" and isinstance(event, yaml.ScalarEvent) and event.implicit[0]:
                raise YamlError(
                    f"{_where(event)}: merge keys (<<) are YAML 1.1 and not supported; write "
                    "the keys out (an alias of a whole mapping, such as model: *plant, works)"
                )
            line = event.start_mark.line + 1 if getattr(event, "start_mark", None) else 0
            if value in node.lines:
                raise YamlError(
                    f"line {line}: duplicate key {clip(repr(value))} in one mapping (first "
                    f"at line {node.lines[value]}); allowed: each key once"
                )
            node.key, node.key_line = value, line
            return
        node.lines[node.key] = node.key_line
        node.value[node.key] = value
        node.key = _NO_KEY

    while True:
        event = parser.get_event()
        if isinstance(event, yaml.StreamEndEvent):
            return result
        if isinstance(event, (yaml.StreamStartEvent, yaml.DocumentEndEvent)):
            continue
        if isinstance(event, yaml.DocumentStartEvent):
            documents += 1
            if documents > 1:
                raise YamlError(f"{_where(event)}: a second YAML document (---); allowed: one")
            continue
        if isinstance(event, yaml.AliasEvent):
            name = event.anchor
            if name in open_anchors:
                raise YamlError(
                    f"{_where(event)}: recursive alias *{clip(name, 60)} (it refers to a node "
                    "that contains it); allowed: aliases of finished nodes"
                )
            if name not in anchors:
                raise YamlError(f"{_where(event)}: undefined alias *{clip(name, 60)}")
            value, size, height = anchors[name]
            aliases += 1
            copied += size
            if aliases > MAX_ALIASES or copied > MAX_ALIAS_NODES:
                raise YamlError(
                    f"{_where(event)}: aliases expand to more than "
                    f"{MAX_ALIAS_NODES if copied > MAX_ALIAS_NODES else MAX_ALIASES} "
                    f"{'nodes' if copied > MAX_ALIAS_NODES else 'uses'} (an alias bomb?); "
                    f"allowed: at most {MAX_ALIASES} alias uses copying {MAX_ALIAS_NODES} "
                    "nodes in all"
                )
            if len(stack) + height > MAX_DEPTH:
                raise YamlError(f"{_where(event)}: nested deeper than {MAX_DEPTH} levels")
            add(_copy(value), size, height, event)
            continue
        tag = getattr(event, "tag", None)
        if isinstance(event, yaml.ScalarEvent):
            where = _where(event)
            if tag == "!":  # the non-specific tag: a string
                value = event.value
            elif tag is None:
                plain = event.implicit[0]  # plain and untagged: resolved by its form
                value = resolve_plain(event.value, where) if plain else event.value
            elif tag in _SCALAR_TAGS:
                value = _tagged(tag, event.value, where)
            else:
                raise YamlError(
                    f"{where}: unsupported tag {clip(tag, 80)}; allowed: plain YAML values "
                    "(the core tags !!str, !!int, !!float, !!bool, !!null at most)"
                )
            if event.anchor is not None:
                anchors[event.anchor] = (value, 1, 0)
            add(value, 1, 0, event)
            continue
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            is_map = isinstance(event, yaml.MappingStartEvent)
            want = f"{_TAG}{'map' if is_map else 'seq'}"
            if tag not in (None, "!", want):
                raise YamlError(
                    f"{_where(event)}: unsupported tag {clip(tag, 80)}; allowed: plain YAML "
                    "mappings and lists"
                )
            if len(stack) >= MAX_DEPTH:
                raise YamlError(
                    f"{_where(event)}: nested deeper than {MAX_DEPTH} levels; a config needs "
                    "a handful"
                )
            if stack and isinstance(stack[-1].value, dict) and stack[-1].key is _NO_KEY:
                raise YamlError(
                    f"{_where(event)}: a mapping key must be a scalar, not a "
                    f"{'mapping' if is_map else 'list'}"
                )
            stack.append(_Node({} if is_map else [], event.anchor))
            if event.anchor is not None:
                open_anchors.add(event.anchor)
            continue
        if isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            node = stack.pop()
            if node.anchor is not None:
                open_anchors.discard(node.anchor)
                anchors[node.anchor] = (node.value, node.size, node.height)
            add(node.value, node.size, node.height, event)
            continue
        raise YamlError(f"{_where(event)}: unexpected YAML event {type(event).__name__}")



# --- writing ---------------------------------------------------------------------------------


_BREAKS = "\x85\u2028\u2029"


class _Dumper(yaml.SafeDumper):
    """Quotes every string that :func:`resolve_plain` would read as something else."""


def _represent_str(dumper, value: str):
    style = None
    try:
        plain = resolve_plain(value)
    except YamlError:
        plain = None
    if not isinstance(plain, str) or plain != value:
        style = "'"
    # Single quotes fold YAML's line breaks (NEL, LS, PS among them): escape those instead.
    if not value.isprintable() or any(c in value for c in _BREAKS):
        style = '"'
    return dumper.represent_scalar(f"{_TAG}str", value, style=style)


_Dumper.add_representer(str, _represent_str)


def dumps(obj: Any) -> str:
    """Plain data → YAML text that :func:`loads` reads back equal (strings that look like
    YAML 1.2 numbers, bools or null are quoted)."""
    return yaml.dump(obj, Dumper=_Dumper, sort_keys=False, allow_unicode=True)
