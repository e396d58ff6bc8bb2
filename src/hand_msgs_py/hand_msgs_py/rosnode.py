"""The rclpy side shared by every node: parameters declared from a config dataclass, and the one Jazzy ``main()``.

``declare_config(node, Config)`` declares one ROS parameter per field of ``Config`` (described and ranged from
:func:`hand_msgs_py.params.describe`), reads them back and builds the validated config, so a node states no
parameter by hand.  :func:`run_node` is the Jazzy entry-point shape (init, spin, shutdown on Ctrl-C or external
shutdown, destroy and try_shutdown in ``finally``) written once; a start-up error is printed on one line and exits 1.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from .params import ParamError, ParamSpec, build, check_ranges, describe, from_ros

T = TypeVar("T")

_TYPES = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
          "float": ParameterType.PARAMETER_DOUBLE, "string": ParameterType.PARAMETER_STRING,
          "float_array": ParameterType.PARAMETER_DOUBLE_ARRAY, "int_array": ParameterType.PARAMETER_INTEGER_ARRAY,
          "string_array": ParameterType.PARAMETER_STRING_ARRAY, "bool_array": ParameterType.PARAMETER_BOOL_ARRAY}


def descriptor(spec: ParamSpec, read_only: bool = True) -> ParameterDescriptor:
    """The ROS ``ParameterDescriptor`` of a spec: type, description, and a range for scalar numbers.

    Parameters are read-only by default: the nodes build their config once at start.
    """
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind], read_only=read_only)
    text = spec.description
    rng = spec.range_text()
    d.description = f"{text} Range {rng}." if rng and rng not in text and not spec.choices else text
    if spec.choices:
        d.additional_constraints = f"one of: {', '.join(spec.choices)}"
    if spec.kind == "float" and spec.lo is not None and spec.hi is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif spec.kind == "int" and spec.lo is not None and spec.hi is not None:
        lo, hi = int(spec.lo) + int(spec.lo_open), int(spec.hi) - int(spec.hi_open)
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif spec.has_range:
        d.additional_constraints = f"range {rng}"
    return d


def declare_specs(node: Node, specs: Sequence[ParamSpec], read_only: bool = True) -> dict[str, Any]:
    """Declare every spec on ``node`` and return the values it was started with (flat names, Python forms).

    Ranges are checked here with a :class:`ParamError` that names the parameter, so an out-of-range override fails
    with the same message whether or not the RMW enforces descriptor ranges.
    """
    values: dict[str, Any] = {}
    for s in specs:
        d = descriptor(s, read_only)
        d.floating_point_range = []                       # checked below with the project's message
        d.integer_range = []
        node.declare_parameter(s.name, s.default, d)
        values[s.name] = from_ros(node.get_parameter(s.name).value, s)
    check_ranges(specs, values)
    return values


def declare_config(node: Node, cls: type[T], prefix: str = "") -> T:
    """Declare the parameters of config dataclass ``cls`` on ``node`` and build the validated config from them."""
    specs = describe(cls, prefix)
    values = declare_specs(node, specs)
    built: T = build(cls, values, prefix)
    return built


def run_node(factory: Callable[[], Node], prog: str, args: Sequence[str] | None = None,
             start: Callable[[Any], None] | None = None,
             fatal: tuple[type[BaseException], ...] = ()) -> int:
    """Run one node the Jazzy way and return the exit status.

    ``factory`` builds the node after ``rclpy.init``; ``start`` (optional) runs once before spinning (e.g. wait for
    a profile).  ``ParamError`` and the exception types in ``fatal`` raised while starting are printed as
    ``<prog>: <message>`` and give status 1; Ctrl-C and an external shutdown give 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node: Node | None = None
    code = 0
    try:
        node = factory()
        if start is not None:
            start(node)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParamError,) + tuple(fatal) as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def main_of(factory: Callable[[], Node], prog: str, start: Callable[[Any], None] | None = None,
            fatal: tuple[type[BaseException], ...] = ()) -> Callable[[Sequence[str] | None], None]:
    """A console-script ``main(args=None)`` for :func:`run_node` that exits with its status when non-zero."""
    def main(args: Sequence[str] | None = None) -> None:
        code = run_node(factory, prog, args, start, fatal)
        if code:
            sys.exit(code)
    main.__doc__ = f"Entry point of ``{prog}``."
    return main
