"""The one validation layer every loader and public entry point goes through.

Files are read as bytes with a size limit and decoded as UTF-8 with the byte
offset of a bad byte in the error. YAML is read by a safe loader that refuses
duplicate keys, nesting deeper than :data:`MAX_DEPTH` and documents that
expand (through aliases) to more than :data:`MAX_NODES` values. Values are
checked by type (a boolean is not a number, a string is not a boolean) and by
a physical range stated in the error. Every error is raised as the caller's
:class:`~cdpr_drake.common.errors.CdprError` subclass, on one line, quoting values
shortened by :func:`short`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import os
import re
import stat
import types
import typing
from typing import Any

import numpy as np
import yaml

from cdpr_drake.common.errors import ArgumentError, CdprError

MAX_FILE_BYTES = 16 * 2**20
"""The largest input file read (bytes): a robot, plan or data file is far smaller."""

MAX_DEPTH = 32
"""The deepest nesting of lists and mappings a YAML file may have."""

MAX_NODES = 200_000
"""The most values a YAML document may hold once its aliases are expanded."""

SMALL_FILE = (2**20, 20_000)
"""(bytes, values): the caps of a file that describes one thing (a robot, a sweep spec). A robot of 800
cables fits; a 14 MB list is refused unread (it took 294 s and 4.9 GB to parse before it was refused)."""

SETTINGS_FILE = (256 * 2**10, 5_000)
"""(bytes, values): the caps of a settings or scenario file (a few dozen values)."""

MAX_COORDINATE = 1e4
"""The largest coordinate (m) of a point: 10 km, far beyond any cable robot."""


def short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (a 300-digit number or a huge list stays readable)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**18:
        return f"an integer of {len(str(abs(value)))} digits"
    try:
        text = repr(value) if not isinstance(value, list | dict | tuple) or _small(value) else _outline(value)
    except (RecursionError, ValueError):
        text = f"a {type(value).__name__}"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _small(value: Any, budget: int = 50) -> bool:
    stack = [value]
    while stack:
        v = stack.pop()
        budget -= 1
        if budget < 0:
            return False
        if isinstance(v, list | tuple):
            stack.extend(v)
        elif isinstance(v, dict):
            stack.extend(v.values())
    return True


def _outline(value: Any) -> str:
    return f"a {type(value).__name__} of {len(value)} items"


# --------------------------------------------------------------------- files
def read_bytes(path: str, error: type[CdprError], max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The file's bytes; a missing, unreadable, oversized or non-regular file (a FIFO, a device, which
    could block or never end) raises ``error`` naming it."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        mode = None  # open() below says what is wrong
    if mode is not None and not stat.S_ISREG(mode) and not stat.S_ISDIR(mode):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a device or socket"
        raise error(f"{path}: is {kind}, not a regular file; not read")
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a file") from None
    except OSError as e:
        raise error(f"{path}: cannot be read ({e.strerror or type(e).__name__})") from None
    if len(data) > max_bytes:
        size = f"{max_bytes // 2**20} MiB" if max_bytes >= 2**20 else f"{max_bytes // 2**10} KiB"
        raise error(f"{path}: larger than {size}; not a file of this kind")
    return data


def read_text(path: str, error: type[CdprError], max_bytes: int = MAX_FILE_BYTES) -> str:
    """The file decoded as UTF-8; a bad byte raises ``error`` with its offset."""
    data = read_bytes(path, error, max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{path}: not UTF-8 text (byte {e.start} is 0x{data[e.start]:02x})") from None
    if "\x00" in text:
        raise error(f"{path}: contains a NUL character (byte {text.index(chr(0))}); not a text file")
    return text.removeprefix("\ufeff")


# ------------------------------------------------------------- number texts
ASCII_NUMBER = re.compile(r"[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?")
"""A number as every loader takes it from text: ASCII digits only. Python's float() also takes "１２",
Arabic-Indic "٣" and "1_0", which a user did not mean as a number (YAML gives them as strings)."""


def parse_number(text: str) -> float | None:
    """The finite number ``text`` spells in ASCII digits (surrounding spaces allowed), else None."""
    text = text.strip()
    if not ASCII_NUMBER.fullmatch(text):
        return None
    value = float(text) + 0.0  # -0 is 0: numpy's random draws refuse a scale of -0.0 ("scale < 0")
    return value if math.isfinite(value) else None


ASCII_INTEGER = re.compile(r"[-+]?[0-9]{1,15}")
"""A whole number as every loader takes it from text: ASCII digits, at most 15 of them."""


def parse_integer(text: str) -> int | None:
    """The whole number ``text`` spells in ASCII digits (surrounding spaces allowed), else None."""
    text = text.strip()
    return int(text) if ASCII_INTEGER.fullmatch(text) else None


# ---------------------------------------------------------------------- YAML
class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader without last-key-wins, unbounded nesting or alias bombs."""

    def __init__(self, stream: str, max_nodes: int = MAX_NODES) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        self._max_nodes = max_nodes

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        self._nodes += 1  # counted as the values are parsed: a huge file is refused at its cap, not at its end
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels at line {mark.line + 1}")
            if self._nodes > self._max_nodes:
                mark = self.peek_event().start_mark
                raise _Refused(
                    f"holds more than {self._max_nodes} values (at line {mark.line + 1}); "
                    "far more than such a file needs, not read"
                )
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, AttributeError, TypeError, OverflowError, KeyError, IndexError) as e:  # cannot build it
            text = node.value if isinstance(node.value, str) else node.tag
            kind = str(node.tag).rsplit(":", 1)[-1]  # int, float, bool, timestamp, ...
            why = (
                ""
                if isinstance(e, (AttributeError, KeyError, IndexError)) or not str(e)
                else f" ({short(str(e).splitlines()[0], 60)})"
            )
            raise _Refused(f"line {node.start_mark.line + 1}: {short(text, 40)} is not a valid {kind}{why}") from None

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            self.flatten_mapping(node)
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise _Refused(
                        f"a mapping key at line {key_node.start_mark.line + 1} is not a plain value"
                    ) from None
                if key in seen:
                    raise _Refused(
                        f"key {short(key)} appears twice (lines {seen[key]} and {key_node.start_mark.line + 1})"
                    )
                seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


# YAML 1.2's core schema in place of PyYAML's 1.1 resolver, for plain (unquoted) scalars. PyYAML reads
# 010 as 8, 1:30 as 90, 0x10 as 16, 1_0 as 10, yes and on as true and 2024-01-01 as a date, and 1e-3 as a
# string. Here 010 is ten, 1e-3 a float, true/false (three spellings each) the only booleans and ~, null or
# nothing the only null. The core schema's 0o and 0x integers are not taken: a file meaning a length does
# not write one, so 0x10 stays a string and is refused where a number belongs. docs/reliability.md has the
# table of every form and its reading, and tests/test_yaml_values.py goes through it.
YAML12_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
YAML12_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
YAML12_INT = re.compile(r"^[-+]?[0-9]+$")
YAML12_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_StrictLoader.yaml_implicit_resolvers = {}  # PyYAML's 1.1 resolvers dropped (bool, int, float, null, timestamp, merge)
for _tag, _pattern, _first in (
    ("null", YAML12_NULL, ["~", "n", "N", ""]),
    ("bool", YAML12_BOOL, list("tTfF")),
    ("int", YAML12_INT, list("-+0123456789")),  # before float: "10" is an int
    ("float", YAML12_FLOAT, list("-+0123456789.")),
):
    _StrictLoader.add_implicit_resolver(f"tag:yaml.org,2002:{_tag}", _pattern, _first)


def _construct_int(loader: _StrictLoader, node: Any) -> int:
    """A whole number in decimal (an explicit ``!!int`` too): ``010`` is ten, not PyYAML's octal eight."""
    text = loader.construct_scalar(node)
    if not YAML12_INT.match(text):
        raise ValueError(f"{text!r} is not a decimal integer")
    return int(text, 10)


def _construct_float(loader: _StrictLoader, node: Any) -> float:
    """A float as YAML 1.2 spells it (``1:30`` and ``1_0`` are not numbers)."""
    text = loader.construct_scalar(node)
    if not YAML12_FLOAT.match(text):
        raise ValueError(f"{text!r} is not a YAML 1.2 float")
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return -math.inf if lowered.startswith("-") else math.inf
    return math.nan if lowered == ".nan" else float(text)


def _construct_bool(loader: _StrictLoader, node: Any) -> bool:
    """true or false (an explicit ``!!bool yes`` is refused: yes is YAML 1.1's, not a boolean here)."""
    text = loader.construct_scalar(node)
    if not YAML12_BOOL.match(text):
        raise ValueError(f"{text!r} is not true or false")
    return text.lower() == "true"


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_int)
_StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_float)
_StrictLoader.add_constructor("tag:yaml.org,2002:bool", _construct_bool)


class _Refused(Exception):
    """A YAML document this program will not read (the message says why)."""


def load_yaml(
    path: str,
    error: type[CdprError],
    limits: tuple[int, int] = (MAX_FILE_BYTES, MAX_NODES),
    max_items: tuple[int, str] | None = None,
) -> Any:
    """Reads a YAML file with :func:`read_text` and :func:`parse_yaml`; ``limits``: (bytes, values) caps;
    ``max_items``: (count, what) the most items any list may hold, and what they are (for the message)."""
    max_bytes, max_nodes = limits
    return parse_yaml(read_text(path, error, max_bytes), path, error, max_nodes, max_items)


def parse_yaml(
    text: str,
    source: str,
    error: type[CdprError],
    max_nodes: int = MAX_NODES,
    max_items: tuple[int, str] | None = None,
) -> Any:
    """The document in ``text``: safe tags only, unique keys, bounded depth and size.

    At most ``max_nodes`` values and, with ``max_items`` (count, what), at most count items in any list,
    counted first by libyaml's event parser (compiled: a file of 20,000 waypoints is refused in a fraction
    of a second, where reading it took 10 s) and again once the aliases are expanded. Raises ``error``
    whose message starts with ``source`` for any YAML the loader refuses or cannot parse.
    """
    _prescan(text, source, error, max_nodes, max_items)
    loader = None
    try:
        loader = _loader(text, max_nodes)
        data = loader.get_single_data()
    except _Refused as e:
        raise error(f"{source}: {e}") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(e, "problem", None) or type(e).__name__
        raise error(f"{source}: not valid YAML{where} ({short(str(problem), 80)})") from None
    except (RecursionError, MemoryError):
        raise error(f"{source}: too deeply nested or too large to read") from None
    except UnicodeError:  # a lone surrogate in a string not read from a file
        raise error(f"{source}: not valid Unicode text") from None
    finally:
        if loader is not None:
            loader.dispose()
    _check_size(data, source, error, max_nodes)
    return data


def _loader(text: str, max_nodes: int) -> _StrictLoader:
    """The strict loader on libyaml's compiled parser when PyYAML has it (three times faster: 10,000
    waypoints in 2 s, not 6), else on PyYAML's own. The compiled parser composes the document without
    :meth:`_StrictLoader.compose_node`; :func:`_prescan` has counted its values and depth already."""
    if getattr(yaml, "__with_libyaml__", False):
        return _CompiledStrictLoader(text, max_nodes)
    return _StrictLoader(text, max_nodes)  # its reader refuses control characters at once


if getattr(yaml, "__with_libyaml__", False):

    class _CompiledStrictLoader(yaml.cyaml.CParser, _StrictLoader):  # type: ignore[misc]
        """:class:`_StrictLoader`'s constructors and YAML 1.2 resolvers on libyaml's parser."""

        def __init__(self, stream: str, max_nodes: int = MAX_NODES) -> None:
            yaml.cyaml.CParser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
            self._depth, self._nodes, self._max_nodes = 0, 0, max_nodes


def _prescan(text: str, source: str, error: type[CdprError], max_nodes: int, max_items: tuple[int, str] | None) -> None:
    """Counts the document's values and each list's items from its events, before anything is built.

    Uses libyaml's compiled parser when PyYAML has it (the wheels do); a syntax error is left to the
    strict loader, which names its line.
    """
    if not getattr(yaml, "__with_libyaml__", False):
        return
    try:
        text.encode("utf-8")
    except UnicodeError:
        raise error(f"{source}: not valid Unicode text") from None
    nodes, depth, items = 0, 0, [0]  # items: the item count of each open list (0 stands for a mapping)
    lists = [False]
    try:
        for event in yaml.parse(text, Loader=yaml.CSafeLoader):
            if isinstance(event, yaml.NodeEvent):
                nodes += 1
                if lists[-1]:
                    items[-1] += 1
                    if max_items is not None and items[-1] > max_items[0]:
                        count, what = max_items
                        raise _Refused(
                            f"a list at line {event.start_mark.line + 1} holds more than {count} items, more than "
                            f"the {count} {what} such a file may hold; not read"
                        )
                if nodes > max_nodes:
                    raise _Refused(
                        f"holds more than {max_nodes} values (at line {event.start_mark.line + 1}); "
                        "far more than such a file needs, not read"
                    )
            if isinstance(event, yaml.SequenceStartEvent | yaml.MappingStartEvent):
                depth += 1
                if depth > MAX_DEPTH:
                    raise _Refused(f"nested deeper than {MAX_DEPTH} levels at line {event.start_mark.line + 1}")
                lists.append(isinstance(event, yaml.SequenceStartEvent))
                items.append(0)
            elif isinstance(event, yaml.SequenceEndEvent | yaml.MappingEndEvent):
                depth -= 1
                lists.pop()
                items.pop()
    except _Refused as e:
        raise error(f"{source}: {e}") from None
    except yaml.YAMLError:
        return  # the strict loader reads it again and says where it is wrong


def _check_size(data: Any, source: str, error: type[CdprError], max_nodes: int) -> None:
    """Refuses a document whose aliases expand it beyond ``max_nodes`` values."""
    count, stack = 0, [data]
    while stack:
        value = stack.pop()
        count += 1
        if count > max_nodes:
            raise error(f"{source}: holds more than {max_nodes} values once its aliases are expanded; not read")
        if isinstance(value, list):
            stack.extend(value)
        elif isinstance(value, dict):
            stack.extend(value.keys())
            stack.extend(value.values())


def mapping(
    value: Any, where: str, error: type[CdprError], keys: set[str] | frozenset[str], required: tuple[str, ...] = ()
) -> dict:
    """``value`` as a mapping with string keys among ``keys`` and every key in ``required``."""
    if not isinstance(value, dict):
        need = f" with {', '.join(required)}" if required else ""
        # A whole file read as one string (a file that is no YAML mapping) is not echoed: it may be anything.
        got = f"text of {len(value)} characters" if isinstance(value, str) else short(value)
        raise error(f"{where}: expected a mapping{need}, got {got}")
    for key in value:
        if not isinstance(key, str):
            raise error(f"{where}: key {short(key)} is not a name")
    unknown = sorted(set(value) - set(keys))
    if unknown:
        name = unknown[0] if len(unknown[0]) <= 40 else unknown[0][:37] + "..."
        close = difflib.get_close_matches(unknown[0], sorted(keys), n=1)
        if close:
            hint = f"did you mean '{close[0]}'?"
        elif len(keys) <= 8:
            hint = f"expected one of {', '.join(sorted(keys))}"
        else:
            hint = "see the schema in the documentation"
        raise error(f"{where}: field '{name}': unknown field ({hint})")
    for key in required:
        if key not in value:
            raise error(f"{where}: field '{key}': missing")
    return value


def of_type(value: Any, kind: Any, where: str, error: type[CdprError]) -> None:
    """Refuses ``value`` (as the strict loader read it) unless it is of the type hint ``kind``.

    ``kind``: bool, int, float, str, ``typing.Any``, ``list[X]``, a union (``X | None``) or a dataclass
    (a mapping of its fields, checked in turn). Drake's ``yaml_load_typed`` would take the quoted "false"
    as false, "2" as a number and 2.0 as the integer 2; the file is checked here before it is loaded.
    """
    if not _fits(value, kind, where, error):
        raise error(f"{where}: expected {_kind_name(kind)}, got {short(value)}")


def _fits(value: Any, kind: Any, where: str, error: type[CdprError]) -> bool:
    origin = typing.get_origin(kind)
    if kind is Any:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_fits(value, k, where, error) for k in typing.get_args(kind))
    if origin is list:
        (item,) = typing.get_args(kind)
        if not isinstance(value, list):
            return False
        for i, v in enumerate(value):
            of_type(v, item, f"{where}[{i}]", error)
        return True
    if dataclasses.is_dataclass(kind):
        hints = typing.get_type_hints(kind)
        for name, v in mapping(value, where, error, set(hints)).items():
            of_type(v, hints[name], f"{where}: field '{name}'", error)
        return True
    if kind is type(None):
        return value is None
    if kind is bool:
        return isinstance(value, bool)
    if kind is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, kind)


def _kind_name(kind: Any) -> str:
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return " or ".join(_kind_name(k) for k in typing.get_args(kind))
    if typing.get_origin(kind) is list:
        return "a list"
    if dataclasses.is_dataclass(kind):
        return "a mapping"
    names = {bool: "true or false", int: "a whole number", float: "a number", str: "a name (a string)"}
    return "nothing (null)" if kind is type(None) else names.get(kind, getattr(kind, "__name__", str(kind)))


def instance(value: Any, kinds: type | tuple[type, ...], where: str) -> Any:
    """``value`` if it is one of ``kinds``; else :class:`~cdpr_drake.common.errors.ArgumentError` naming the
    argument, what it expects and what it got (a bare AttributeError deep inside said neither)."""
    if isinstance(value, kinds):
        return value
    wanted = " or ".join(k.__name__ for k in (kinds if isinstance(kinds, tuple) else (kinds,)))
    got = "None" if value is None else f"a {type(value).__name__} ({short(value, 40)})"
    hint = (
        " (load one first: CableRobot.load(name or file))" if wanted == "CableRobot" and isinstance(value, str) else ""
    )
    raise ArgumentError(f"{where}: expected a {wanted}, got {got}{hint}")


# -------------------------------------------------------------------- values
def number(
    value: Any,
    where: str,
    error: type[CdprError],
    lo: float = -math.inf,
    hi: float = math.inf,
    unit: str = "",
    lo_open: bool = False,
) -> float:
    """``value`` as a finite float in [lo, hi] (or (lo, hi] with ``lo_open``); a bool is not a number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise error(f"{where}: expected a number, got {short(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    u = f" {unit}" if unit else ""
    if not math.isfinite(v):
        raise error(f"{where}: expected a finite number, got {short(value)}")
    if v < lo or v > hi or (lo_open and v == lo):
        bracket = "(" if lo_open else "["
        raise error(f"{where}: {v:.6g}{u} is out of range {bracket}{lo:g}, {hi:g}]{u}")
    return v


def integer(value: Any, where: str, error: type[CdprError], lo: int, hi: int) -> int:
    """``value`` as an int in [lo, hi]; a bool or a float is not an integer."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise error(f"{where}: expected a whole number, got {short(value)}")
    v = int(value)
    if not lo <= v <= hi:
        shown = short(v) if abs(v) > 10**18 else str(v)
        raise error(f"{where}: {shown} is out of range [{lo}, {hi}]")
    return v


def boolean(value: Any, where: str, error: type[CdprError]) -> bool:
    """``value`` as a bool; only true and false are booleans (not "false", not 0)."""
    if not isinstance(value, bool | np.bool_):
        raise error(f"{where}: expected true or false, got {short(value)}")
    return bool(value)


def string(value: Any, where: str, error: type[CdprError], max_length: int = 200) -> str:
    """``value`` as a one-line string of at most ``max_length`` characters."""
    if not isinstance(value, str):
        raise error(f"{where}: expected a name (a string), got {short(value)}")
    if len(value) > max_length or "\n" in value or "\r" in value:
        raise error(f"{where}: expected a one-line name of at most {max_length} characters")
    return value


def choice(value: Any, where: str, error: type[CdprError], options: tuple[str, ...] | list[str]) -> str:
    """``value`` as one of ``options``."""
    if not isinstance(value, str) or value not in options:
        raise error(f"{where}: expected one of {', '.join(options)}, got {short(value)}")
    return value


def array(
    value: Any,
    where: str,
    error: type[CdprError],
    shape: tuple[int | None, ...] | None = None,
    lo: float = -math.inf,
    hi: float = math.inf,
    unit: str = "",
    broadcast: bool = False,
) -> np.ndarray:
    """``value`` (nested lists, a number or a numeric array) as a finite float array.

    ``shape`` may hold None for a free axis; with ``broadcast`` a single number
    fills the shape. Booleans, strings and integers beyond float range are
    refused; every element must lie in [lo, hi].
    """
    a = _to_float_array(value, where, error)
    if broadcast and a.ndim == 0 and shape is not None and None not in shape:
        a = np.full(tuple(int(s) for s in shape if s is not None), float(a))
    if shape is not None and (
        a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=False))
    ):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise error(f"{where}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise error(f"{where}: contains a non-finite number")
    if a.size and (a.min() < lo or a.max() > hi):
        bad = a.flat[int(np.argmax((a.ravel() < lo) | (a.ravel() > hi)))]
        u = f" {unit}" if unit else ""
        raise error(f"{where}: {bad:.6g}{u} is out of range [{lo:g}, {hi:g}]{u}")
    return a


def _to_float_array(value: Any, where: str, error: type[CdprError]) -> np.ndarray:
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise error(f"{where}: expected numbers, got an array of {value.dtype}")
        with np.errstate(over="ignore"):
            return np.array(value, dtype=float)
    bad = _first_non_number(value)
    if bad is not None:
        raise error(f"{where}: expected numbers, got {short(bad)}")
    try:
        with np.errstate(over="ignore"):
            return np.array(value, dtype=float)
    except OverflowError:
        raise error(f"{where}: an integer is beyond the range of a float") from None
    except (TypeError, ValueError):
        raise error(f"{where}: expected numbers in rows of equal length, got {short(value)}") from None


def _first_non_number(value: Any) -> Any:
    """The first element of nested lists that is not a real number (bools included), else None."""
    stack, seen = [value], 0
    while stack:
        v = stack.pop()
        seen += 1
        if seen > MAX_NODES:
            return f"more than {MAX_NODES} values"
        if isinstance(v, list | tuple):
            stack.extend(v)
        elif isinstance(v, np.ndarray):
            if v.dtype.kind not in "iuf":
                return v
        elif isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
            return v
        elif isinstance(v, numbers.Integral) and abs(int(v)) > 2**1023:
            return v
    return None
