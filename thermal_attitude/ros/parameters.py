"""A parameter schema (:class:`thermal_attitude.model.params.Param`) as ROS 2 parameters.

* :func:`startup_values` checks everything given to the node at start-up
  (``--params-file``, ``-p``): unknown names and bad values raise ValueError
  naming the parameter and its range, so ``main`` can exit with one line.
* :func:`declare` declares every schema entry with a ParameterDescriptor:
  description with unit and allowed values, FloatingPointRange /
  IntegerRange where both bounds are finite, ``read_only`` for start-up-only
  names, dynamic typing for lists (rclpy declares an empty list as a byte
  array, which would refuse a list of numbers later; the schema checks the
  items).  Open lower bounds (``L > 0``) cannot be expressed by a ROS range,
  whose bounds are inclusive; the schema check rejects them at set time.
* :class:`ParameterGate` validates each set request as a whole (atomic: the
  new set is the current one with all requested changes, checked by
  ``params.validate`` and then by the node's own ``prepare``); a rejection
  carries the reason (the name, the real range) and changes nothing, and is
  counted and logged whether the schema, the node or rclpy rejects it.
  Whole numbers are accepted for float parameters, as at start-up.
  Accepted sets are handed to the node's ``apply`` after rclpy has stored them.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Callable, Iterable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterException
from rclpy.parameter import Parameter

from ..model import params as P

ROS_OWNED = frozenset({"use_sim_time", "start_type_description_service"})
"""Parameters rclpy declares itself; they are not part of any schema."""


def python_value(value):
    """A parameter value as a plain Python value (arrays become lists)."""
    if isinstance(value, (array, tuple)) or type(value).__name__ == "ndarray":
        return list(value)
    return value


def overrides(node) -> dict:
    """Parameter values given to the node at start-up (params files, -p), without rclpy's own."""
    return {
        name: python_value(p.value)
        for name, p in node._parameter_overrides.items()  # noqa: SLF001 - rclpy keeps them only here
        if name not in ROS_OWNED and not name.startswith("qos_overrides.")
    }


def startup_values(node, schema: dict[str, P.Param], validate: Callable | None = None) -> dict:
    """The validated full parameter set from the node's start-up overrides (ValueError on any problem).

    ``validate(values)`` completes and checks the set (default: :func:`params.validate` with ``schema``).

    An empty list in a params file or ``-p name:=[]`` reaches rclpy without a type (NOT_SET, None);
    for a list parameter of the schema that is the empty list.
    """
    values = overrides(node)
    for name, value in values.items():
        if value is None and name in schema and schema[name].kind is list:
            values[name] = []
    return P.validate(values, schema=schema) if validate is None else validate(values)


def usage_lines(schema: dict[str, P.Param]) -> str:
    """One ``name  description [unit], default`` line per parameter, for a node's ``--help``."""
    return "\n".join(f"  {name:<20} {p.description}{f' [{p.unit}]' if p.unit else ''}, default {p.default!r}"
                     for name, p in schema.items())


def descriptor(name: str, param: P.Param, read_only: bool = False) -> ParameterDescriptor:
    """ParameterDescriptor for one schema entry."""
    unit = f" [{param.unit}]" if param.unit else ""
    d = ParameterDescriptor(
        name=name,
        description=f"{param.description}{unit}",
        additional_constraints=f"allowed: {param.allowed()}{unit}",
        read_only=read_only,
        dynamic_typing=param.kind is list,  # rclpy types an empty list BYTE_ARRAY; the schema checks the items
    )
    bounded = param.lo is not None and param.hi is not None
    if bounded and param.kind is float and math.isfinite(param.lo) and math.isfinite(param.hi):
        d.floating_point_range = [FloatingPointRange(from_value=float(param.lo), to_value=float(param.hi), step=0.0)]
    elif bounded and param.kind is int:
        d.integer_range = [IntegerRange(from_value=int(param.lo), to_value=int(param.hi), step=1)]
    return d


def declare(node, schema: dict[str, P.Param], values: dict, read_only: Iterable[str] = ()) -> None:
    """Declare every schema entry with its validated value (start-up overrides were already folded in)."""
    read_only = set(read_only)
    node.declare_parameters(
        "",
        [(name, values[name], descriptor(name, param, name in read_only)) for name, param in schema.items()],
        ignore_override=True,
    )


class ParameterGate:
    """Atomic validation of parameter changes for one node, and the count of every rejected set.

    ``prepare(new_values, changed_names)`` may raise ValueError (the set is
    rejected with its message) and returns whatever ``apply(prepared)``
    needs; ``apply`` runs once the set is stored.  ``values`` is always the
    accepted set.

    :meth:`set` stands in front of rclpy's own checks (the node's
    ``set_parameters_atomically``, which the parameter services call, goes
    through it, see :class:`GatedParameters`): a whole number for a float
    parameter becomes a float, as at start-up; a set with an unknown name,
    a value out of the schema's range or of the wrong type, or a read-only
    name is rejected here with a reason that names it and states the real
    range.  Every rejected set, whoever rejects it, is counted in
    ``rejected`` and logged.
    """

    def __init__(self, node, schema: dict[str, P.Param], values: dict, prepare: Callable, apply: Callable,
                 read_only: Iterable[str] = (), validate: Callable | None = None):
        self.schema = schema
        self._validate = validate or (lambda changes, base: P.validate(changes, base=base, schema=schema))
        self.values = dict(values)
        self.rejected = 0
        self.last_rejection = ""
        self._node = node
        self._read_only = frozenset(read_only)
        self._prepare, self._apply = prepare, apply
        self._pending = None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def set(self, parameter_list, rclpy_set: Callable) -> SetParametersResult:
        """Check ``parameter_list`` against the schema, then set it through ``rclpy_set``; the result."""
        parameter_list = [self._as_float(p) for p in parameter_list]
        try:
            self._check(parameter_list)
            result = rclpy_set(parameter_list)
        except (ValueError, ParameterException) as exc:
            result = SetParametersResult(successful=False, reason=str(exc))
        if not result.successful:
            self.rejected += 1
            self.last_rejection = result.reason
            self._node.get_logger().warning(f"parameter change rejected: {result.reason}")
        return result

    def _as_float(self, parameter: Parameter) -> Parameter:
        param = self.schema.get(parameter.name)
        if param is not None and param.kind is float and parameter.type_ == Parameter.Type.INTEGER:
            return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
        return parameter

    def _check(self, parameter_list) -> None:
        changes = {p.name: python_value(p.value) for p in parameter_list if p.name not in ROS_OWNED}
        unknown = sorted(set(changes) - set(self.schema))
        if unknown:
            raise ValueError(f"unknown parameter(s) {', '.join(unknown)} (not declared by "
                             f"{self._node.get_fully_qualified_name()}; see docs/parameters.md)")
        read_only = sorted(set(changes) & self._read_only)
        if read_only:
            raise ValueError(f"parameter(s) {', '.join(read_only)} are read-only (start-up only: set them in the"
                             " parameter file or with -p)")
        self._validate(changes, self.values)

    def _on_set(self, parameters) -> SetParametersResult:
        changes = {p.name: python_value(p.value) for p in parameters if p.name not in ROS_OWNED}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            new_values = self._validate(changes, self.values)
            prepared = self._prepare(new_values, frozenset(changes))
        except ValueError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self._pending = (new_values, prepared)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters) -> None:
        if self._pending is None:
            return
        new_values, prepared = self._pending
        self._pending = None
        self.values = new_values
        self._apply(prepared)


class GatedParameters:
    """Node mixin: the parameter services' sets go through the node's :class:`ParameterGate` (``self._gate``).

    rclpy's parameter services call ``node.set_parameters_atomically``; this
    override hands the request to the gate, which checks it against the
    schema before rclpy's own checks run, and counts every rejection.
    """

    def set_parameters_atomically(self, parameter_list):
        return self._gate.set(parameter_list, super().set_parameters_atomically)
