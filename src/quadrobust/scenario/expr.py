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
import sys
from typing import Any

import numpy as np

from quadrobust.errors import ExpressionError

MAX_EXPRESSION_CHARS = 2000
MAX_NODES = 400
MAX_DEPTH = 100
# Distinct nodes (shared subexpressions counted once) of a derivative: the number of array
# operations that evaluating it costs. Real expressions stay far below: the built-in scenarios
# need at most 13, a 44-term Fourier series at the parse caps ~470 in its second derivative.
# Nestings the parse caps admit reach ~1800 for one chain ~100 deep (((t**t)**t)...) and
# 2500-4300 when several chains fill the 400 parts; 2000 keeps one chain and refuses the rest,
# so what the derivatives add stays within ~0.3 s at 80,001 samples (measured on 2 CPUs).
MAX_DERIVED_NODES = 2_000
EVAL_CHUNK = 8_192  # samples per block in evaluate: 64 kB arrays, cache-resident, bounded memory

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
        try:  # an integer literal such as 1 followed by 400 zeros has no float
            value = float(v)
        except OverflowError:
            digits = str(v)
            raise ExpressionError(
                f"the number {digits[:12]}... ({len(digits)} digits) is beyond the "
                f"floating-point range (about {sys.float_info.max:.3g}); write it in "
                "scientific notation within that range") from None
        if not math.isfinite(value):
            raise ExpressionError("numbers must be finite")
        return ("num", value)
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


def children(n: Node) -> tuple[Node, ...]:
    op = n[0]
    if op in ("num", "t"):
        return ()
    if op == "neg":
        return (n[1],)
    if op == "call":
        return (n[2],)
    return (n[1], n[2])


def nodes(*roots: Node) -> list[Node]:
    """The distinct nodes under `roots`, by identity, each listed after its children.

    Derivatives share subtrees (d(sin a) = cos(a)*a' holds `a` twice), so an expression is a
    DAG: walking it as a tree costs exponential time in its depth, walking the distinct nodes
    costs its size. Iterative, so no depth reaches Python's recursion limit. Every node listed
    is reachable from `roots`, hence alive while the caller holds them: ids stay unique.
    """
    seen: set[int] = set()
    order: list[Node] = []
    stack: list[tuple[Node, bool]] = [(r, False) for r in reversed(roots)]
    while stack:
        node, expanded = stack.pop()
        if expanded:
            order.append(node)
            continue
        if id(node) in seen:
            continue
        seen.add(id(node))
        stack.append((node, True))
        stack.extend((c, False) for c in reversed(children(node)) if id(c) not in seen)
    return order


def share(root: Node) -> Node:
    return share_all([root])[0]


def share_all(roots: list[Node]) -> list[Node]:
    """The same expression with structurally equal subexpressions made one node (hash-consing).

    Differentiation rebuilds parts that exist already (the second derivative of sin(a) holds a
    new sin(a) beside the old one); merging them makes each distinct subexpression cost one
    array operation. Equal nodes evaluate to equal arrays, so no value changes; numbers are
    keyed by their exact bits (0.0 and -0.0 stay apart).
    """
    table: dict[tuple[Any, ...], Node] = {}
    canon: dict[int, Node] = {}
    order = nodes(*roots)  # keeps the input nodes alive while their ids are keys
    for m in order:
        op = m[0]
        if op == "num":
            key: tuple[Any, ...] = ("num", float(m[1]).hex())
            new = m
        elif op == "t":
            key, new = ("t",), m
        elif op == "call":
            a = canon[id(m[2])]
            key, new = ("call", m[1], id(a)), (m if a is m[2] else ("call", m[1], a))
        else:
            kids = tuple(canon[id(c)] for c in m[1:])
            key = (op, *map(id, kids))
            new = m if all(k is c for k, c in zip(kids, m[1:], strict=True)) else (op, *kids)
        canon[id(m)] = table.setdefault(key, new)
    return [canon[id(r)] for r in roots]


def size(*roots: Node) -> int:
    """Number of distinct subexpressions of `roots` together: the array operations that
    evaluate_all computes."""
    return len(nodes(*share_all(list(roots))))


def diff(n: Node) -> Node:
    """d/dt of a node (exact; sign' = 0 and abs' = sign away from 0).

    Each distinct node is differentiated once (memo by identity, kept for this call only), so
    the result is a DAG whose size grows by a bounded factor per call; the result is refused
    above MAX_DERIVED_NODES distinct nodes, which bounds the cost of evaluating it.
    """
    n = share(n)
    order = nodes(n)  # holds every input node alive, so the ids in `d` stay unique
    d: dict[int, Node] = {}
    for m in order:
        d[id(m)] = _diff_rule(m, d)
    out = share(d[id(n)])
    count = len(nodes(out))
    if count > MAX_DERIVED_NODES:
        raise ExpressionError(
            f"the derivative of this expression is too large ({count} distinct parts, more than "
            f"the {MAX_DERIVED_NODES} allowed; references are differentiated twice): simplify "
            "it, with fewer nested functions, products, quotients and powers of t")
    return out


def _diff_rule(n: Node, d: dict[int, Node]) -> Node:
    """The derivative rule of one node, given the derivatives `d` of its children (by id)."""
    op = n[0]
    if op == "num":
        return ZERO
    if op == "t":
        return ONE
    if op == "neg":
        return fold(("neg", d[id(n[1])]))
    if op in ("add", "sub"):
        return fold((op, d[id(n[1])], d[id(n[2])]))
    if op == "mul":
        a, b = n[1], n[2]
        return fold(("add", fold(("mul", d[id(a)], b)), fold(("mul", a, d[id(b)]))))
    if op == "div":
        a, b = n[1], n[2]
        num = fold(("sub", fold(("mul", d[id(a)], b)), fold(("mul", a, d[id(b)]))))
        return fold(("div", num, fold(("pow", b, ("num", 2.0)))))
    if op == "pow":
        a, b = n[1], n[2]
        if is_const(b):
            return fold(("mul", fold(("mul", b, fold(("pow", a, ("num", b[1] - 1.0))))),
                         d[id(a)]))
        # a^b (b' ln a + b a'/a)
        term = fold(("add", fold(("mul", d[id(b)], ("call", "log", a))),
                     fold(("div", fold(("mul", b, d[id(a)])), a))))
        return fold(("mul", n, term))
    if op == "call":
        name, a = n[1], n[2]
        da = d[id(a)]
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
    return evaluate_all([n], t)[0]


def evaluate_all(roots: list[Node], t: np.ndarray) -> list[np.ndarray]:
    """Evaluate several nodes at the times `t` (e.g. a signal and its derivatives, which share
    most of their parts); each result has t's shape.

    Each distinct subexpression is computed once per block of EVAL_CHUNK samples and dropped
    after its last use, so the cost is size() array operations and the memory a few blocks per
    live node, whatever the number of samples. NumPy's ufuncs act element by element, so the
    sharing and the blocking change no value.
    """
    t = np.asarray(t, dtype=np.float64)
    flat = t.reshape(-1)
    roots = share_all(roots)
    order = nodes(*roots)
    pos = {id(m): i for i, m in enumerate(order)}
    last = list(range(len(order)))  # last[i]: position of the last node that reads node i
    for i, m in enumerate(order):
        for c in children(m):
            last[pos[id(c)]] = i
    keep = {id(r) for r in roots}
    drop: list[list[int]] = [[] for _ in order]
    for i, j in enumerate(last):
        if id(order[i]) not in keep:
            drop[j].append(id(order[i]))
    outs = [np.empty(flat.shape) for _ in roots]
    with np.errstate(all="ignore"):
        for lo in range(0, flat.size, EVAL_CHUNK):
            v = _eval_block(order, drop, flat[lo:lo + EVAL_CHUNK])
            for out, r in zip(outs, roots, strict=True):
                out[lo:lo + EVAL_CHUNK] = v[id(r)]
    return [out.reshape(t.shape) for out in outs]


def _eval_block(order: list[Node], drop: list[list[int]], t: np.ndarray) -> dict[int, Any]:
    v: dict[int, Any] = {}
    for i, n in enumerate(order):
        op = n[0]
        if op == "num":
            r = n[1]
        elif op == "t":
            r = t
        elif op == "neg":
            r = -v[id(n[1])]
        elif op == "call":
            r = _NUMPY[n[1]](v[id(n[2])])
        else:
            a = v[id(n[1])]
            b = v[id(n[2])]
            if op == "add":
                r = a + b
            elif op == "sub":
                r = a - b
            elif op == "mul":
                r = a * b
            elif op == "div":
                r = np.divide(a, b)
            else:
                r = np.power(a, b)
        v[id(n)] = r
        for k in drop[i]:  # free each intermediate array after its last reader
            del v[k]
    return v


def depends_on_t(n: Node) -> bool:
    return any(m[0] == "t" for m in nodes(n))


def constant_value(text: str) -> float:
    """A constant expression (no t), e.g. ``"4*pi"`` for a piece's `until`."""
    n = parse(text)
    if depends_on_t(n):
        raise ExpressionError("must be a constant (it may not contain t)")
    return float(evaluate(n, np.zeros(())))
