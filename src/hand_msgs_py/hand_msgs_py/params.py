"""Node parameters stated once: a config dataclass's fields are the parameters, its field docstrings their text.

A config dataclass documents each field with a string literal right below it (the attribute-docstring convention);
optional ``field(metadata=...)`` keys refine it:

* ``range``: ``(lo, hi)`` inclusive bounds (ints or floats), put into the ROS ``ParameterDescriptor`` and checked by
  :func:`check_ranges`. Without it, a description ending in an interval such as ``[0, 1]`` or ``(0, 0.2]`` gives the
  range (the same text a reader sees; open ends are checked as open).
* ``choices``: the allowed values of a string parameter (named in the description and checked).
* ``ros_type``: ``"string"`` for a field whose Python type is a union that ROS cannot hold (stored comma-separated).
* ``param``: ``False`` to keep a field out of the ROS parameters (a value only code sets).

:func:`describe` turns a dataclass into :class:`ParamSpec` rows (nested dataclasses flatten into ``outer.inner``
names); the rclpy side (:mod:`hand_msgs_py.rosparams`) declares them, and :func:`yaml_document` and
:func:`markdown_table` write the params files and README tables from the same rows, so none of them can drift.
This module does not import rclpy.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import math
import re
import textwrap
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import yaml

from .errors import HandMsgsError

_INTERVAL_RE = re.compile(r"([\[(])\s*(-?[0-9.eE+-]+|-inf)\s*,\s*(-?[0-9.eE+-]+|inf)\s*([\])])\s*\.?\s*$")


class ParamError(HandMsgsError, ValueError):
    """A parameter value that its declaration refuses (names the parameter and the allowed values)."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"parameter '{name}': {message}")
        self.name = name


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: flat name, default, ROS kind, description and optional bounds or choices."""

    name: str
    default: Any
    kind: str
    """``bool``, ``int``, ``float``, ``string``, ``float_array``, ``int_array``, ``string_array`` or ``bool_array``."""
    description: str
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    path: tuple[str, ...] = ()
    """Field names from the outer dataclass down to this field (``("carve", "leaf_size")``)."""

    @property
    def has_range(self) -> bool:
        """True when the spec carries numeric bounds."""
        return self.lo is not None or self.hi is not None

    def range_text(self) -> str:
        """The bounds as an interval (``[0, 1]``, ``(0, 0.2]``) or the choices; "" when there are none."""
        if self.choices:
            return " | ".join(self.choices)
        if not self.has_range:
            return ""
        lo = "-inf" if self.lo is None else _num(self.lo)
        hi = "inf" if self.hi is None else _num(self.hi)
        return f"{'(' if self.lo_open else '['}{lo}, {hi}{')' if self.hi_open else ']'}"

    def check(self, value: Any) -> None:
        """Raise :class:`ParamError` when ``value`` is outside the bounds or choices (elementwise for arrays)."""
        if self.choices and str(value) not in self.choices:
            raise ParamError(self.name, f"must be one of {list(self.choices)}, got {value!r}")
        if not self.has_range or isinstance(value, (str, bool)):
            return
        values = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if isinstance(v, (str, bool)):
                continue
            fv = float(v)
            bad = (not math.isfinite(fv) and not (self.lo is None or self.hi is None)) or math.isnan(fv)
            if self.lo is not None and (fv < self.lo or (self.lo_open and fv == self.lo)):
                bad = True
            if self.hi is not None and (fv > self.hi or (self.hi_open and fv == self.hi)):
                bad = True
            if bad:
                raise ParamError(self.name, f"must be in {self.range_text()}, got {value!r}")


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The attribute docstrings of a dataclass (the string literal below each field), whitespace folded."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            src = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        tree = ast.parse(src)
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for a, b in itertools.pairwise(body):
            if (isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr)
                    and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str)):
                docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def _kind_of(tp: Any, default: Any, meta: Mapping[str, Any]) -> str:
    if "ros_type" in meta:
        return str(meta["ros_type"])
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "string"
    if isinstance(default, (tuple, list)):
        args = typing.get_args(tp)
        elem = args[0] if args else (type(default[0]) if default else float)
        if elem is bool:
            return "bool_array"
        if elem is int:
            return "int_array"
        if elem is str:
            return "string_array"
        return "float_array"
    raise TypeError(f"no ROS parameter type for {tp!r} (default {default!r}): give metadata ros_type")


def _default_of(f: dataclasses.Field[Any]) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise TypeError(f"field {f.name!r} has no default: every parameter needs one")


def describe(cls: type, prefix: str = "", instance: Any = None) -> list[ParamSpec]:
    """The parameters of dataclass ``cls`` (defaults from ``instance`` when given), nested dataclasses flattened."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    out: list[ParamSpec] = []
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("param", True) is False or not f.init:
            continue
        default = getattr(instance, f.name) if instance is not None else _default_of(f)
        name = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(default) and not isinstance(default, type):
            out.extend(replace_path(s, f.name) for s in describe(type(default), f"{name}.", default))
            continue
        kind = _kind_of(hints.get(f.name), default, meta)
        desc = docs.get(f.name, "")
        lo = hi = None
        lo_open = hi_open = False
        if "range" in meta:
            lo, hi = (None if v is None else float(v) for v in meta["range"])
        else:
            m = _INTERVAL_RE.search(desc)
            if m is not None and kind in ("int", "float", "float_array", "int_array"):
                lo = None if m.group(2) == "-inf" else float(m.group(2))
                hi = None if m.group(3) == "inf" else float(m.group(3))
                lo_open, hi_open = m.group(1) == "(", m.group(4) == ")"
        choices = tuple(str(c) for c in meta.get("choices", ()))
        if choices and "one of" not in desc:
            desc = f"{desc} One of: {', '.join(choices)}.".strip()
        out.append(ParamSpec(name, to_ros(default, kind), kind, desc, lo, hi, lo_open, hi_open, choices, (f.name,)))
    return out


def replace_path(spec: ParamSpec, outer: str) -> ParamSpec:
    """``spec`` with ``outer`` prepended to its field path (for nested dataclasses)."""
    return dataclasses.replace(spec, path=(outer,) + spec.path)


def to_ros(value: Any, kind: str) -> Any:
    """A config value as a ROS parameter value of ``kind`` (tuples -> lists, unions -> comma-separated strings)."""
    if kind == "string":
        if isinstance(value, (tuple, list)):
            return ",".join(str(v) for v in value)
        return str(value)
    if kind == "float":
        return float(value)
    if kind == "int":
        return int(value)
    if kind == "bool":
        return bool(value)
    if kind.endswith("_array"):
        conv = {"float_array": float, "int_array": int, "string_array": str, "bool_array": bool}[kind]
        return [conv(v) for v in value]
    raise TypeError(f"unknown parameter kind {kind!r}")


def from_ros(value: Any, spec: ParamSpec) -> Any:
    """A ROS parameter value back to the config field's Python form (lists -> tuples; ints accepted as floats)."""
    if spec.kind.endswith("_array"):
        return tuple(value)
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def check_ranges(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> None:
    """Check every value against its spec's bounds and choices (raises :class:`ParamError` on the first bad one)."""
    for s in specs:
        if s.name in values:
            s.check(values[s.name])


def build(cls: type, values: Mapping[str, Any], prefix: str = "") -> Any:
    """Construct dataclass ``cls`` from flat parameter ``values`` (missing names keep their defaults).

    Values are checked against the declared bounds first; the dataclass's own validation then runs as usual.
    """
    specs = describe(cls, prefix)
    check_ranges(specs, values)
    return _build(cls, values, prefix)


def _build(cls: type, values: Mapping[str, Any], prefix: str) -> Any:
    kwargs: dict[str, Any] = {}
    specs = {s.name: s for s in describe(cls, prefix)}
    for f in dataclasses.fields(cls):
        if f.metadata.get("param", True) is False or not f.init:
            continue
        name = f"{prefix}{f.name}"
        default = _default_of(f)
        if dataclasses.is_dataclass(default) and not isinstance(default, type):
            kwargs[f.name] = _build(type(default), values, f"{name}.")
        elif name in values:
            kwargs[f.name] = from_ros(values[name], specs[name])
    return cls(**kwargs)


def flat_values(instance: Any, prefix: str = "") -> dict[str, Any]:
    """The ROS parameter values of a config instance (flat names, ROS types): the inverse of :func:`build`."""
    return {s.name: s.default for s in describe(type(instance), prefix, instance)}


def yaml_document(node_name: str, specs: Sequence[ParamSpec], header: str = "") -> str:
    """A ROS 2 params file for one node (``/**/<node_name>: ros__parameters: ...``) with a comment per parameter."""
    lines = [f"# {line}".rstrip() for line in header.splitlines()] if header else []
    lines += [f"/**/{node_name}:", "  ros__parameters:"]
    for s in specs:
        text = s.description
        rng = s.range_text()
        if rng and rng not in text and not s.choices:
            text = f"{text} Range {rng}."
        for chunk in textwrap.wrap(text, 110) or [""]:
            lines.append(f"    # {chunk}".rstrip())
        dumped = yaml.safe_dump({s.name: s.default}, default_flow_style=True, width=10_000).strip()
        lines.append(f"    {dumped[1:-1] if dumped.startswith('{') else dumped}")
    return "\n".join(lines) + "\n"


def markdown_table(specs: Sequence[ParamSpec]) -> str:
    """A Markdown table (parameter, default, range, meaning) of ``specs``, for README generation."""
    rows = ["| parameter | default | range | meaning |", "|---|---|---|---|"]
    for s in specs:
        default = yaml.safe_dump(s.default, default_flow_style=True, width=10_000).strip()
        default = default.removesuffix("...").strip()
        rows.append(f"| `{s.name}` | `{default}` | {s.range_text()} | {s.description.replace('|', '/')} |")
    return "\n".join(rows) + "\n"


def check_fields(instance: Any, prefix: str = "") -> None:
    """Check a config instance's own field values against the ranges and choices its declaration states.

    Meant for ``__post_init__``: the bounds written in the field docstrings (or metadata) are then enforced on
    direct construction too, so they are stated once.  Nested dataclass fields are left to their own
    ``__post_init__``.  Raises :class:`ParamError` naming ``prefix`` + the field.
    """
    for s in describe(type(instance), prefix):
        if len(s.path) == 1:
            s.check(getattr(instance, s.path[0]))


_KIND_TYPES: dict[str, tuple[type, ...]] = {"bool": (bool,), "int": (int,), "float": (int, float), "string": (str,)}


def check_kind(spec: ParamSpec, value: Any) -> None:
    """Raise :class:`ParamError` when ``value`` is not of ``spec``'s ROS kind (an int passes for a float; arrays
    are checked element by element).  Catches a params file or ``--set`` value of the wrong type before use."""
    kind = spec.kind
    if kind.endswith("_array"):
        if not isinstance(value, (list, tuple)):
            raise ParamError(spec.name, f"must be a list ({kind}), got {value!r}")
        elem = kind.removesuffix("_array")
        for v in value:
            if not isinstance(v, _KIND_TYPES[elem]) or (elem != "bool" and isinstance(v, bool)):
                raise ParamError(spec.name, f"must be a list of {elem}, got {value!r}")
        return
    if not isinstance(value, _KIND_TYPES[kind]) or (kind != "bool" and isinstance(value, bool)):
        raise ParamError(spec.name, f"must be a {kind}, got {value!r}")
