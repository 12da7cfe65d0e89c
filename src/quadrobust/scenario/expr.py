"""Whitelisted expressions of time in the chapter's notation, exact derivatives, NumPy evaluation.

An expression string such as ``"0.5*cos(0.5*t)"`` or ``"(1 + pi/2)*exp(-0.2*(t - 40))"`` is
parsed with :mod:`ast` and accepted only if every node is in the whitelist: numbers, the names
``t``, ``pi`` and ``e``, the operators ``+ - * / **``, unary ``-``/``+`` and calls of the
functions in :data:`FUNCTIONS` with one argument. Nothing is ever passed to ``eval``.
Derivatives are symbolic (rules below), so a reference's first and second derivatives are exact.

Nodes are tuples: ("num", v), ("t",), (op, a, b) for op in add/sub/mul/div/pow, ("neg", a),
("call", name, a).
"""

from __future__ import annotations

import ast
import math
from typing import Any

import numpy as np

from quadrobust.errors import ExpressionError

MAX_EXPRESSION_CHARS = 2000
MAX_NODES = 400
MAX_DEPTH = 100

FUNCTIONS = ("sin", "cos", "tan", "exp", "log", "sqrt", "tanh", "abs", "sign", "atan")
CONSTANTS = {"pi": math.pi, "e": math.e}

Node = tuple[Any, ...]
ZERO: Node = ("num", 0.0)
ONE: Node = ("num", 1.0)

_BINOPS = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}


def parse(text: str) -> Node:
    """Parse and check an expression; raise ExpressionError saying what is not allowed."""
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression string, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_CHARS:
        raise ExpressionError(f"expression is {len(text)} characters, more than {MAX_EXPRESSION_CHARS}")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"not a valid expression ({exc.msg})") from None
    except (ValueError, RecursionError, MemoryError):
        raise ExpressionError("expression cannot be parsed (too deeply nested or invalid)") from None
    count = [0]
    return _convert(tree.body, 0, count)


def _convert(node: ast.AST, depth: int, count: list[int]) -> Node:
    count[0] += 1
    if count[0] > MAX_NODES:
        raise ExpressionError(f"expression has more than {MAX_NODES} parts")
    if depth > MAX_DEPTH:
        raise ExpressionError(f"expression is nested deeper than {MAX_DEPTH}")
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ExpressionError(f"only real numbers are allowed, got {v!r}")
        if not math.isfinite(float(v)):
            raise ExpressionError("numbers must be finite")
        return ("num", float(v))
    if isinstance(node, ast.Name):
        if node.id == "t":
            return ("t",)
        if node.id in CONSTANTS:
            return ("num", CONSTANTS[node.id])
        raise ExpressionError(
            f"unknown name '{node.id}'; allowed names: t, pi, e and functions {', '.join(FUNCTIONS)}"
        )
    if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
        return fold((_BINOPS[type(node.op)], _convert(node.left, depth + 1, count),
                     _convert(node.right, depth + 1, count)))
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        inner = _convert(node.operand, depth + 1, count)
        return fold(("neg", inner)) if isinstance(node.op, ast.USub) else inner
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name):
            raise ExpressionError("only plain function calls such as sin(t) are allowed")
        name = node.func.id
        if name not in FUNCTIONS:
            raise ExpressionError(f"unknown function '{name}'; allowed: {', '.join(FUNCTIONS)}")
        if len(node.args) != 1 or node.keywords:
            raise ExpressionError(f"function '{name}' takes exactly one argument")
        return fold(("call", name, _convert(node.args[0], depth + 1, count)))
    what = {
        ast.Attribute: "attribute access", ast.Subscript: "subscripts", ast.Lambda: "lambdas",
        ast.Compare: "comparisons", ast.BoolOp: "boolean operators", ast.IfExp: "conditionals",
        ast.List: "lists", ast.Tuple: "tuples", ast.Dict: "dicts", ast.Set: "sets",
        ast.NamedExpr: "assignments", ast.JoinedStr: "strings", ast.Starred: "starred arguments",
    }.get(type(node), type(node).__name__)
    if isinstance(node, ast.BinOp):
        what = f"operator {type(node.op).__name__}"
    raise ExpressionError(
        f"{what} not allowed; use numbers, t, pi, e, + - * / **, and {', '.join(FUNCTIONS)}"
    )


def is_const(n: Node) -> bool:
    return n[0] == "num"


def fold(n: Node) -> Node:
    """Constant folding and the 0/1 identities, so derivatives stay small."""
    op = n[0]
    if op == "neg":
        a = n[1]
        if is_const(a):
            return ("num", -a[1])
        if a[0] == "neg":
            return a[1]
        return n
    if op == "call":
        a = n[2]
        if is_const(a):
            return ("num", _const_call(n[1], a[1]))
        return n
    if op in ("add", "sub", "mul", "div", "pow"):
        a, b = n[1], n[2]
        if is_const(a) and is_const(b):
            return ("num", _const_binop(op, a[1], b[1]))
        if op == "add":
            if a == ZERO:
                return b
            if b == ZERO:
                return a
        elif op == "sub":
            if b == ZERO:
                return a
            if a == ZERO:
                return fold(("neg", b))
        elif op == "mul":
            if a == ZERO or b == ZERO:
                return ZERO
            if a == ONE:
                return b
            if b == ONE:
                return a
        elif op == "div":
            if a == ZERO:
                return ZERO
            if b == ONE:
                return a
        elif op == "pow":
            if b == ZERO:
                return ONE
            if b == ONE:
                return a
    return n


def _const_binop(op: str, a: float, b: float) -> float:
    try:
        if op == "add":
            v = a + b
        elif op == "sub":
            v = a - b
        elif op == "mul":
            v = a * b
        elif op == "div":
            v = a / b
        else:
            v = a**b
            if isinstance(v, complex):
                raise ValueError
    except (ZeroDivisionError, OverflowError, ValueError):
        raise ExpressionError(f"constant part {a} {op} {b} is undefined or overflows") from None
    if not math.isfinite(v):
        raise ExpressionError(f"constant part {a} {op} {b} is not finite")
    return float(v)


def _const_call(name: str, a: float) -> float:
    with np.errstate(all="ignore"):
        v = float(_NUMPY[name](np.float64(a)))
    if not math.isfinite(v):
        raise ExpressionError(f"{name}({a}) is undefined or not finite")
    return v


def diff(n: Node) -> Node:
    """d/dt of a node (exact; sign' = 0 and abs' = sign away from 0)."""
    op = n[0]
    if op == "num":
        return ZERO
    if op == "t":
        return ONE
    if op == "neg":
        return fold(("neg", diff(n[1])))
    if op in ("add", "sub"):
        return fold((op, diff(n[1]), diff(n[2])))
    if op == "mul":
        a, b = n[1], n[2]
        return fold(("add", fold(("mul", diff(a), b)), fold(("mul", a, diff(b)))))
    if op == "div":
        a, b = n[1], n[2]
        num = fold(("sub", fold(("mul", diff(a), b)), fold(("mul", a, diff(b)))))
        return fold(("div", num, fold(("pow", b, ("num", 2.0)))))
    if op == "pow":
        a, b = n[1], n[2]
        if is_const(b):
            return fold(("mul", fold(("mul", b, fold(("pow", a, ("num", b[1] - 1.0))))), diff(a)))
        # a^b (b' ln a + b a'/a)
        term = fold(("add", fold(("mul", diff(b), ("call", "log", a))),
                     fold(("div", fold(("mul", b, diff(a))), a))))
        return fold(("mul", n, term))
    if op == "call":
        name, a = n[1], n[2]
        da = diff(a)
        if da == ZERO:
            return ZERO
        outer = {
            "sin": lambda: ("call", "cos", a),
            "cos": lambda: ("neg", ("call", "sin", a)),
            "tan": lambda: ("add", ONE, ("pow", ("call", "tan", a), ("num", 2.0))),
            "exp": lambda: n,
            "log": lambda: ("div", ONE, a),
            "sqrt": lambda: ("div", ("num", 0.5), n),
            "tanh": lambda: ("sub", ONE, ("pow", n, ("num", 2.0))),
            "abs": lambda: ("call", "sign", a),
            "sign": lambda: ZERO,
            "atan": lambda: ("div", ONE, ("add", ONE, ("pow", a, ("num", 2.0)))),
        }[name]()
        return fold(("mul", outer, da))
    raise AssertionError(op)


_NUMPY = {
    "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp, "log": np.log, "sqrt": np.sqrt,
    "tanh": np.tanh, "abs": np.abs, "sign": np.sign, "atan": np.arctan,
}


def evaluate(n: Node, t: np.ndarray) -> np.ndarray:
    """Evaluate a node at the times `t` (float64 array); the result has t's shape."""
    t = np.asarray(t, dtype=np.float64)
    with np.errstate(all="ignore"):
        return np.broadcast_to(_eval(n, t), t.shape).astype(np.float64)


def _eval(n: Node, t: np.ndarray) -> Any:
    op = n[0]
    if op == "num":
        return n[1]
    if op == "t":
        return t
    if op == "neg":
        return -_eval(n[1], t)
    if op == "call":
        return _NUMPY[n[1]](_eval(n[2], t))
    a = _eval(n[1], t)
    b = _eval(n[2], t)
    if op == "add":
        return a + b
    if op == "sub":
        return a - b
    if op == "mul":
        return a * b
    if op == "div":
        return np.divide(a, b)
    return np.power(a, b)


def depends_on_t(n: Node) -> bool:
    return any(depends_on_t(c) for c in n[1:] if isinstance(c, tuple)) or n[0] == "t"


def constant_value(text: str) -> float:
    """A constant expression (no t), e.g. ``"4*pi"`` for a piece's `until`."""
    n = parse(text)
    if depends_on_t(n):
        raise ExpressionError("must be a constant (it may not contain t)")
    return float(_eval(n, np.zeros(())))
