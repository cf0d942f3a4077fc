"""Check expressions: arithmetic over trace columns (``abs(f_x - f_x_des)``; + − * / **,
abs sqrt minimum maximum sign exp log sin cos), parsed safely (no attribute, subscript
or call other than those functions; at most :data:`MAX_EXPRESSION_CHARS` characters and
:data:`MAX_EXPRESSION_NODES` operations, so that neither the parser nor the evaluator
recurses deeper than Python allows) and evaluated with numpy."""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import shorten

#: The functions a check expression may call, by name.
FUNCTIONS: dict[str, Callable[..., Any]] = {
    "abs": np.abs, "sqrt": np.sqrt, "minimum": np.minimum, "maximum": np.maximum,
    "sign": np.sign, "exp": np.exp, "log": np.log, "sin": np.sin, "cos": np.cos,
}


_BINOPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
           ast.Div: np.divide, ast.Pow: np.power}


#: the longest check expression [characters] and its most operations and operands
MAX_EXPRESSION_CHARS = 500
MAX_EXPRESSION_NODES = 400

_ALLOWED_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Constant, ast.Load,
                  ast.USub, ast.UAdd, ast.Call, *_BINOPS)


def parse_expression(text: str) -> ast.Expression:
    """Parse a check expression; ValueError for anything but arithmetic on names (and for
    one longer than :data:`MAX_EXPRESSION_CHARS` or with more than
    :data:`MAX_EXPRESSION_NODES` nodes)."""
    shown = shorten(repr(text), 60)
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ValueError(f"too long ({len(text)} characters; at most "
                         f"{MAX_EXPRESSION_CHARS}): {shown}")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"not an expression: {shown} ({exc.msg})") from None
    except (RecursionError, MemoryError):
        raise ValueError(f"nested too deeply: {shown}") from None
    nodes = list(ast.walk(tree))
    if len(nodes) > MAX_EXPRESSION_NODES:
        raise ValueError(f"too many terms ({len(nodes)} nodes; at most "
                         f"{MAX_EXPRESSION_NODES}): {shown}")
    for node in nodes:
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise ValueError(f"unknown function in {shown}; allowed: {sorted(FUNCTIONS)}")
        elif not isinstance(node, _ALLOWED_NODES):
            raise ValueError(f"{type(node).__name__} is not allowed in {shown}")
    return tree


def evaluate_expression(text: str, columns: dict[str, np.ndarray]) -> np.ndarray:
    """The value of a check expression over trace columns (numpy arrays)."""
    tree = parse_expression(text)

    def ev(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, int | float) or isinstance(node.value, bool):
                raise ValueError(f"only numbers are allowed, got {node.value!r}")
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in columns:
                raise ValueError(f"no trace column {node.id!r}; columns: {sorted(columns)}")
            return columns[node.id]
        if isinstance(node, ast.UnaryOp):
            value = ev(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp):
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.Call):
            return FUNCTIONS[node.func.id](*[ev(a) for a in node.args])  # type: ignore[union-attr]
        raise ValueError(f"cannot evaluate {ast.dump(node)}")  # pragma: no cover

    with np.errstate(all="ignore"):
        return np.asarray(ev(tree), dtype=float) * np.ones(len(columns["t"]))

