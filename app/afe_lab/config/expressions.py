"""Check expressions: arithmetic over trace columns (``abs(f_x - f_x_des)``; + − * / **,
abs sqrt minimum maximum sign exp log sin cos), parsed safely (no attribute, subscript
or call other than those functions) and evaluated with numpy."""

from __future__ import annotations

import ast
from collections.abc import Callable
from typing import Any

import numpy as np

#: The functions a check expression may call, by name.
FUNCTIONS: dict[str, Callable[..., Any]] = {
    "abs": np.abs, "sqrt": np.sqrt, "minimum": np.minimum, "maximum": np.maximum,
    "sign": np.sign, "exp": np.exp, "log": np.log, "sin": np.sin, "cos": np.cos,
}


_BINOPS = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply,
           ast.Div: np.divide, ast.Pow: np.power}


_ALLOWED_NODES = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Name, ast.Constant, ast.Load,
                  ast.USub, ast.UAdd, ast.Call, *_BINOPS)


def parse_expression(text: str) -> ast.Expression:
    """Parse a check expression; ValueError for anything but arithmetic on names."""
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"not an expression: {text!r} ({exc.msg})") from None
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                raise ValueError(f"unknown function in {text!r}; allowed: {sorted(FUNCTIONS)}")
        elif not isinstance(node, _ALLOWED_NODES):
            raise ValueError(f"{type(node).__name__} is not allowed in {text!r}")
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

