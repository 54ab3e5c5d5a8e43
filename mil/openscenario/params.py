"""OpenSCENARIO parameters: declarations, `$name` references and `${...}` expressions.

Expressions are parsed with Python's `ast` and evaluated over a small whitelist: + - * / %,
comparisons, not/and/or, unary minus, parentheses, and the functions of OpenSCENARIO 1.2
(sign, min, max, abs, round, floor, ceil, sqrt, pow). `$name` inside an expression names a
parameter.
"""

from __future__ import annotations

import ast
import math
import operator
import re
from collections.abc import Mapping
from typing import Any

_REF = re.compile(r"^\$([A-Za-z_][A-Za-z0-9_]*)$")
_EXPR = re.compile(r"^\$\{(.*)\}$", re.S)
_NAME_IN_EXPR = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")
_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Mod: math.fmod,
}
_COMPARE = {
    ast.Eq: operator.eq,
    ast.NotEq: operator.ne,
    ast.Lt: operator.lt,
    ast.LtE: operator.le,
    ast.Gt: operator.gt,
    ast.GtE: operator.ge,
}
_FUNCTIONS = {
    "sign": lambda x: math.copysign(1.0, x) if x != 0 else 0.0,
    "min": min,
    "max": max,
    "abs": abs,
    "round": lambda x: float(math.floor(x + 0.5)),
    "floor": lambda x: float(math.floor(x)),
    "ceil": lambda x: float(math.ceil(x)),
    "sqrt": math.sqrt,
    "pow": math.pow,
}
TYPES = ("double", "integer", "unsignedInt", "unsignedShort", "string", "boolean", "dateTime")


def convert(kind: str, text: Any) -> Any:
    """A declared parameter value of OpenSCENARIO type `kind` (ValueError if it does not fit)."""
    if kind == "double":
        return float(text)
    if kind in ("integer", "unsignedInt", "unsignedShort"):
        value = float(text)
        if not value.is_integer() or (kind != "integer" and value < 0):
            raise ValueError(f"{text!r} is not an {kind}")
        return int(value)
    if kind == "boolean":
        if isinstance(text, bool):
            return text
        if str(text) in ("true", "false"):
            return str(text) == "true"
        raise ValueError(f"{text!r} is not a boolean (true or false)")
    return text if isinstance(text, str) else str(text)


class Parameters:
    """Parameter values by name; `resolve` turns an attribute text into its value."""

    def __init__(self, values: Mapping[str, Any] | None = None) -> None:
        self.values: dict[str, Any] = dict(values or {})

    def child(self) -> Parameters:
        return Parameters(self.values)

    def resolve(self, text: str) -> Any:
        ref = _REF.match(text)
        if ref:
            return self.lookup(ref.group(1))
        expr = _EXPR.match(text)
        if expr:
            return self.evaluate(expr.group(1))
        return text

    def lookup(self, name: str) -> Any:
        if name not in self.values:
            raise ValueError(f"parameter ${name} is not declared")
        return self.values[name]

    def evaluate(self, source: str) -> Any:
        names: dict[str, str] = {}

        def swap(m: re.Match[str]) -> str:
            names[f"p_{m.group(1)}"] = m.group(1)
            return f"p_{m.group(1)}"

        try:
            tree = ast.parse(_NAME_IN_EXPR.sub(swap, source).strip(), mode="eval")
        except SyntaxError:
            raise ValueError(f"not an expression: {source!r}") from None
        try:
            return self._eval(tree.body, names)
        except (ZeroDivisionError, OverflowError) as exc:
            raise ValueError(f"{source!r}: {exc}") from None
        except TypeError:
            raise ValueError(f"{source!r}: wrong types in the expression") from None

    def _eval(self, node: ast.AST, names: dict[str, str]) -> Any:
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in names:
            value = self.lookup(names[node.id])
            return float(value) if isinstance(value, int) and not isinstance(value, bool) else value
        if isinstance(node, ast.Name) and node.id in ("true", "false"):
            return node.id == "true"
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            return _BINARY[type(node.op)](
                self._eval(node.left, names), self._eval(node.right, names)
            )
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            v = self._eval(node.operand, names)
            return -v if isinstance(node.op, ast.USub) else v
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
            return not self._eval(node.operand, names)
        if isinstance(node, ast.BoolOp):
            values = [bool(self._eval(v, names)) for v in node.values]
            return all(values) if isinstance(node.op, ast.And) else any(values)
        if isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _COMPARE:
            left = self._eval(node.left, names)
            return _COMPARE[type(node.ops[0])](left, self._eval(node.comparators[0], names))
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCTIONS
            and not node.keywords
        ):
            args = [self._eval(a, names) for a in node.args]
            return float(_FUNCTIONS[node.func.id](*args))
        raise ValueError(f"not supported in an expression: {ast.unparse(node)!r}")
