"""Safe expressions: the small Python-like expression language of docs/language.md §2.

User text is parsed with :mod:`ast` and checked against a whitelist of node
kinds; the tree is then turned into a tree of plain Python closures that this
module evaluates itself. User text is never handed to ``eval``/``exec`` or
compiled into a code object. Limits:

- source length ≤ :data:`MAX_LENGTH` characters, tree depth ≤ :data:`MAX_DEPTH`;
- results of ``+`` and ``*`` on strings and lists ≤ :data:`MAX_SIZE` items;
- lists and dicts built nest ≤ :data:`MAX_VALUE_DEPTH` levels;
- integers ≤ :data:`MAX_INT_BITS` bits (``9**9**9`` is refused before it is computed);
- a step budget per evaluation (:data:`MAX_STEPS`), charged for every operation
  and for the items a built-in function walks.

Errors are :class:`ExpressionError`; the interpreter and compiler add the node.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Callable, Mapping
from functools import lru_cache
from typing import Any, cast

MAX_LENGTH = 1000
MAX_DEPTH = 32
MAX_SIZE = 100_000
MAX_VALUE_DEPTH = 48
"""Deepest nesting of lists and dicts an expression may build: deeper values could not be
sent as events nor stored (a program document nests at most 64 levels,
:data:`app.store.MAX_DEPTH`)."""
MAX_INT_BITS = 4096
MAX_STEPS = 200_000

#: Functions an expression may call.
FUNCTIONS = ("len", "min", "max", "abs", "round", "int", "float", "str", "sum", "any", "all")


class ExpressionError(ValueError):
    """An expression that cannot be parsed, is not allowed, or failed while evaluating."""

    def __init__(self, message: str, expression: str = ""):
        super().__init__(message)
        self.message = message
        self.expression = expression

    def __str__(self) -> str:
        if self.expression:
            return f"{self.message} (in expression {self.expression!r})"
        return self.message


class _Budget:
    __slots__ = ("left",)

    def __init__(self, steps: int):
        self.left = steps

    def charge(self, n: int = 1) -> None:
        self.left -= n
        if self.left < 0:
            raise ExpressionError("evaluation step budget exceeded")


Evaluator = Callable[[Mapping[str, Any], _Budget], Any]


class Expression:
    """A parsed, checked expression; :meth:`evaluate` runs it over a variable map."""

    __slots__ = ("source", "names", "_fn")

    def __init__(self, source: str, names: frozenset[str], fn: Evaluator):
        self.source = source
        #: Variable names the expression reads.
        self.names = names
        self._fn = fn

    def evaluate(self, variables: Mapping[str, Any], max_steps: int = MAX_STEPS) -> Any:
        """The value of the expression; raises :class:`ExpressionError`."""
        try:
            return self._fn(variables, _Budget(max_steps))
        except ExpressionError as e:
            if not e.expression:
                e.expression = self.source
            raise
        except (RecursionError, MemoryError, OverflowError) as e:
            raise ExpressionError(f"evaluation too large: {type(e).__name__}", self.source) from None

    def __repr__(self) -> str:
        return f"Expression({self.source!r})"


# --------------------------------------------------------------------------- checks on values


def _size_check(v: Any) -> Any:
    if isinstance(v, (str, list, tuple)) and len(v) > MAX_SIZE:
        raise ExpressionError(f"result too large ({len(v)} items; at most {MAX_SIZE})")
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > MAX_INT_BITS:
        raise ExpressionError(f"integer too large (more than {MAX_INT_BITS} bits)")
    return v


def _weight(v: Any, budget: _Budget) -> int:
    """Items in a value, nested ones included and shared ones counted each time they appear.

    Raises once past :data:`MAX_SIZE`: containers built by expressions stay small, so
    printing or comparing them cannot blow up.
    """
    if not isinstance(v, (list, tuple, dict)):
        return 1
    total = 0
    stack = [(v, 1)]
    while stack:
        x, depth = stack.pop()
        if depth > MAX_VALUE_DEPTH:
            raise ExpressionError(f"value nested more than {MAX_VALUE_DEPTH} levels deep")
        items = x.values() if isinstance(x, dict) else x
        total += len(x) + 1
        if total > MAX_SIZE:
            raise ExpressionError(f"value too large (more than {MAX_SIZE} items in all)")
        budget.charge(len(x) // 32 + 1)
        stack.extend((y, depth + 1) for y in items if isinstance(y, (list, tuple, dict)))
    return total


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) or isinstance(v, bool)


def _int_bits(v: Any) -> int:
    if isinstance(v, int):
        return abs(v).bit_length()
    return 0


def _add(a: Any, b: Any, budget: _Budget) -> Any:
    if isinstance(a, (str, list, tuple)) and type(a) is type(b):
        n = len(a) + len(b)
        if n > MAX_SIZE:
            raise ExpressionError(f"result too large ({n} items; at most {MAX_SIZE})")
        budget.charge(n // 64)
        if isinstance(a, str):
            return a + cast(str, b)
        r = a + cast(Any, b)
        _weight(r, budget)
        return r
    if _is_num(a) and _is_num(b):
        return _size_check(a + b)
    raise ExpressionError(f"cannot add {_tname(a)} and {_tname(b)}")


def _mul(a: Any, b: Any, budget: _Budget) -> Any:
    if isinstance(a, int) and isinstance(b, (str, list, tuple)):
        a, b = b, a
    if isinstance(a, (str, list, tuple)) and isinstance(b, int):
        n = len(a) * max(b, 0)
        if n > MAX_SIZE:
            raise ExpressionError(f"result too large ({n} items; at most {MAX_SIZE})")
        budget.charge(n // 64)
        if not isinstance(a, str) and n:
            w = _weight(a, budget) * b
            if w > MAX_SIZE:
                raise ExpressionError(f"value too large (more than {MAX_SIZE} items in all)")
        return a * b
    if _is_num(a) and _is_num(b):
        if isinstance(a, int) and isinstance(b, int) and _int_bits(a) + _int_bits(b) > MAX_INT_BITS:
            raise ExpressionError(f"integer too large (more than {MAX_INT_BITS} bits)")
        return a * b
    raise ExpressionError(f"cannot multiply {_tname(a)} and {_tname(b)}")


def _pow(a: Any, b: Any, budget: _Budget) -> Any:
    if not (_is_num(a) and _is_num(b)):
        raise ExpressionError(f"cannot raise {_tname(a)} to {_tname(b)}")
    if isinstance(a, int) and isinstance(b, int) and b > 0 and abs(a) > 1:
        bits = math.log2(abs(a)) * b
        if bits > MAX_INT_BITS:
            raise ExpressionError(f"integer too large (about {bits:.3g} bits; at most {MAX_INT_BITS})")
    try:
        r = a**b
    except ZeroDivisionError:
        raise ExpressionError("zero cannot be raised to a negative power") from None
    except OverflowError:
        raise ExpressionError("number too large") from None
    if isinstance(r, complex):
        raise ExpressionError("result is not a real number")
    return r


def _num_op(name: str, op: Callable[[Any, Any], Any]) -> Callable[[Any, Any, _Budget], Any]:
    def f(a: Any, b: Any, budget: _Budget) -> Any:
        if not (_is_num(a) and _is_num(b)):
            raise ExpressionError(f"cannot apply {name} to {_tname(a)} and {_tname(b)}")
        try:
            return op(a, b)
        except ZeroDivisionError:
            raise ExpressionError("division by zero") from None
        except OverflowError:
            raise ExpressionError("number too large") from None

    return f


_BINOPS: dict[type, Callable[[Any, Any, _Budget], Any]] = {
    ast.Add: _add,
    ast.Sub: _num_op("-", lambda a, b: a - b),
    ast.Mult: _mul,
    ast.Div: _num_op("/", lambda a, b: a / b),
    ast.FloorDiv: _num_op("//", lambda a, b: a // b),
    ast.Mod: _num_op("%", lambda a, b: a % b),
    ast.Pow: _pow,
}

_CMPOPS: dict[type, Callable[[Any, Any], bool]] = {
    ast.Eq: lambda a, b: a == b,
    ast.NotEq: lambda a, b: a != b,
    ast.Lt: lambda a, b: a < b,
    ast.LtE: lambda a, b: a <= b,
    ast.Gt: lambda a, b: a > b,
    ast.GtE: lambda a, b: a >= b,
    ast.In: lambda a, b: a in b,
    ast.NotIn: lambda a, b: a not in b,
    ast.Is: lambda a, b: a is b,
    ast.IsNot: lambda a, b: a is not b,
}


def _tname(v: Any) -> str:
    if v is None:
        return "null"
    return {bool: "bool", int: "int", float: "float", str: "string", list: "list",
            tuple: "list", dict: "dict"}.get(type(v), type(v).__name__)


# --------------------------------------------------------------------------- functions


def _iterable(v: Any, fname: str, budget: _Budget) -> list | tuple | str | dict:
    if not isinstance(v, (list, tuple, str, dict)):
        raise ExpressionError(f"{fname}() needs a list, got {_tname(v)}")
    budget.charge(len(v))
    return v


def _f_len(budget: _Budget, *args: Any) -> int:
    if len(args) != 1:
        raise ExpressionError("len() takes exactly one argument")
    return len(_iterable(args[0], "len", budget))


def _minmax(name: str, pick: Callable) -> Callable:
    def f(budget: _Budget, *args: Any) -> Any:
        if not args:
            raise ExpressionError(f"{name}() needs at least one argument")
        items = _iterable(args[0], name, budget) if len(args) == 1 else args
        if not items:
            raise ExpressionError(f"{name}() of an empty list")
        try:
            return pick(items)
        except TypeError:
            raise ExpressionError(f"{name}() of values that cannot be compared") from None

    return f


def _f_abs(budget: _Budget, *args: Any) -> Any:
    if len(args) != 1 or not _is_num(args[0]):
        raise ExpressionError("abs() takes one number")
    return abs(args[0])


def _f_round(budget: _Budget, *args: Any) -> Any:
    if not 1 <= len(args) <= 2 or not _is_num(args[0]):
        raise ExpressionError("round() takes a number and optional digits")
    if len(args) == 2:
        if not isinstance(args[1], int) or abs(args[1]) > 100:
            raise ExpressionError("round() digits must be an integer in [-100, 100]")
        return round(args[0], args[1])
    try:
        return round(args[0])
    except (OverflowError, ValueError) as e:
        raise ExpressionError(f"round(): {e}") from None


def _f_int(budget: _Budget, *args: Any) -> int:
    if len(args) != 1 or not isinstance(args[0], (int, float, str)):
        raise ExpressionError("int() takes one number or string")
    v = args[0]
    if isinstance(v, str) and len(v) > 1000:
        raise ExpressionError("int() of a string longer than 1000 characters")
    try:
        return _size_check(int(v))
    except (ValueError, OverflowError) as e:
        raise ExpressionError(f"int(): {e}") from None


def _f_float(budget: _Budget, *args: Any) -> float:
    if len(args) != 1 or not isinstance(args[0], (int, float, str)):
        raise ExpressionError("float() takes one number or string")
    try:
        return float(args[0])
    except (ValueError, OverflowError) as e:
        raise ExpressionError(f"float(): {e}") from None


def _f_str(budget: _Budget, *args: Any) -> str:
    if len(args) != 1:
        raise ExpressionError("str() takes exactly one argument")
    return _size_check(to_text(args[0], budget))


def _f_sum(budget: _Budget, *args: Any) -> Any:
    if len(args) != 1:
        raise ExpressionError("sum() takes one list")
    total: Any = 0
    for v in _iterable(args[0], "sum", budget):
        if not _is_num(v):
            raise ExpressionError(f"sum() of a list holding {_tname(v)}")
        total = _add(total, v, budget)
    return total


def _f_any(budget: _Budget, *args: Any) -> bool:
    if len(args) != 1:
        raise ExpressionError("any() takes one list")
    return any(_iterable(args[0], "any", budget))


def _f_all(budget: _Budget, *args: Any) -> bool:
    if len(args) != 1:
        raise ExpressionError("all() takes one list")
    return all(_iterable(args[0], "all", budget))


_FUNCS: dict[str, Callable[..., Any]] = {
    "len": _f_len,
    "min": _minmax("min", min),
    "max": _minmax("max", max),
    "abs": _f_abs,
    "round": _f_round,
    "int": _f_int,
    "float": _f_float,
    "str": _f_str,
    "sum": _f_sum,
    "any": _f_any,
    "all": _f_all,
}
assert set(_FUNCS) == set(FUNCTIONS)


def to_text(v: Any, budget: _Budget | None = None) -> str:
    """Text of a value as a Log message shows it (JSON-like for containers)."""
    if isinstance(v, str):
        return v
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        try:
            return str(v)
        except ValueError:
            raise ExpressionError("integer too large to print") from None
    if isinstance(v, float):
        return repr(v)
    import json

    if budget is not None:
        budget.charge(len(v) if hasattr(v, "__len__") else 1)
    try:
        return json.dumps(v, default=str)
    except (TypeError, ValueError, RecursionError):
        return repr(type(v).__name__)


# --------------------------------------------------------------------------- building closures


def _refuse(what: str) -> ExpressionError:
    return ExpressionError(f"{what} is not allowed in expressions")


_REFUSED = {
    ast.Attribute: "attribute access (`a.b`)",
    ast.Lambda: "lambda",
    ast.ListComp: "a list comprehension",
    ast.SetComp: "a set comprehension",
    ast.DictComp: "a dict comprehension",
    ast.GeneratorExp: "a generator expression",
    ast.NamedExpr: "assignment (`:=`)",
    ast.Starred: "unpacking (`*x`)",
    ast.JoinedStr: "an f-string",
    ast.FormattedValue: "an f-string",
    ast.Await: "await",
    ast.Yield: "yield",
    ast.YieldFrom: "yield",
    ast.Set: "a set",
}


class _Builder:
    def __init__(self) -> None:
        self.names: set[str] = set()
        self.depth = 0

    def build(self, node: ast.AST) -> Evaluator:
        m = getattr(self, "_" + type(node).__name__, None)
        if m is None:
            what = _REFUSED.get(type(node), f"`{type(node).__name__}`")
            raise _refuse(what)
        self.depth += 1
        # Levels are the constructs around the innermost operand: `[[x]]` is nested 2 deep.
        if self.depth > MAX_DEPTH + 1:
            raise ExpressionError(f"expression nested deeper than {MAX_DEPTH} levels")
        try:
            return m(node)
        finally:
            self.depth -= 1

    def _Constant(self, node: ast.Constant) -> Evaluator:
        v = node.value
        if not (v is None or isinstance(v, (bool, int, float, str))):
            raise _refuse(f"a {type(v).__name__} literal")
        _size_check(v)

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            return v

        return f

    def _Name(self, node: ast.Name) -> Evaluator:
        name = node.id
        if name.startswith("_"):
            raise ExpressionError(f"name {name!r}: names starting with '_' are not allowed")
        if name in _FUNCS:
            raise ExpressionError(f"{name!r} is a function; call it like {name}(...)")
        if name in ("true", "false", "null"):
            const = {"true": True, "false": False, "null": None}[name]

            def fc(vars: Mapping[str, Any], budget: _Budget) -> Any:
                return const

            return fc
        self.names.add(name)

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            try:
                return vars[name]
            except KeyError:
                raise ExpressionError(f"variable {name!r} is not set") from None

        return f

    def _List(self, node: ast.List | ast.Tuple) -> Evaluator:
        items = [self.build(e) for e in node.elts]

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge(len(items))
            r = [g(vars, budget) for g in items]
            if any(isinstance(x, (list, tuple, dict)) for x in r):
                _weight(r, budget)
            return r

        return f

    _Tuple = _List

    def _Dict(self, node: ast.Dict) -> Evaluator:
        if any(k is None for k in node.keys):
            raise _refuse("dict unpacking (`**x`)")
        pairs = [(self.build(cast(ast.expr, k)), self.build(v))  # no None key: refused above
                 for k, v in zip(node.keys, node.values, strict=True)]

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge(len(pairs))
            out = {}
            for kf, vf in pairs:
                k = kf(vars, budget)
                if not isinstance(k, (str, int, float, bool)) and k is not None:
                    raise ExpressionError(f"dict key must be a string or number, got {_tname(k)}")
                out[k] = vf(vars, budget)
            if any(isinstance(x, (list, tuple, dict)) for x in out.values()):
                _weight(out, budget)
            return out

        return f

    def _BinOp(self, node: ast.BinOp) -> Evaluator:
        op = _BINOPS.get(type(node.op))
        if op is None:
            raise _refuse(f"operator `{type(node.op).__name__}`")
        # A left-associative chain `a + b - c …` is one level, evaluated without recursion.
        chain = [(op, node.right)]
        first = node.left
        while isinstance(first, ast.BinOp) and type(first.op) in _BINOPS:
            chain.append((_BINOPS[type(first.op)], first.right))
            first = first.left
        chain.reverse()
        left = self.build(first)
        rights = [(o, self.build(r)) for o, r in chain]

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            v = left(vars, budget)
            for o, right in rights:
                budget.charge()
                v = o(v, right(vars, budget), budget)
            return v

        return f

    def _UnaryOp(self, node: ast.UnaryOp) -> Evaluator:
        operand = self.build(node.operand)
        if isinstance(node.op, ast.Not):
            def fn(vars: Mapping[str, Any], budget: _Budget) -> Any:
                budget.charge()
                return not operand(vars, budget)

            return fn
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            neg = isinstance(node.op, ast.USub)

            def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
                budget.charge()
                v = operand(vars, budget)
                if not _is_num(v):
                    raise ExpressionError(f"cannot negate {_tname(v)}")
                return -v if neg else +v

            return f
        raise _refuse("operator `~`")

    def _BoolOp(self, node: ast.BoolOp) -> Evaluator:
        parts = [self.build(v) for v in node.values]
        is_and = isinstance(node.op, ast.And)

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge()
            v: Any = None
            for p in parts:
                v = p(vars, budget)
                if is_and and not v:
                    return v
                if not is_and and v:
                    return v
            return v

        return f

    def _Compare(self, node: ast.Compare) -> Evaluator:
        ops = []
        for o in node.ops:
            fn = _CMPOPS.get(type(o))
            if fn is None:
                raise _refuse(f"comparison `{type(o).__name__}`")
            ops.append(fn)
        first = self.build(node.left)
        rest = [self.build(c) for c in node.comparators]

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge(len(ops))
            a = first(vars, budget)
            for op, g in zip(ops, rest, strict=True):
                b = g(vars, budget)
                if isinstance(b, (list, tuple, str, dict)):
                    budget.charge(len(b) // 16)
                try:
                    ok = op(a, b)
                except TypeError:
                    raise ExpressionError(f"cannot compare {_tname(a)} and {_tname(b)}") from None
                if not ok:
                    return False
                a = b
            return True

        return f

    def _IfExp(self, node: ast.IfExp) -> Evaluator:
        test, body, orelse = self.build(node.test), self.build(node.body), self.build(node.orelse)

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge()
            return body(vars, budget) if test(vars, budget) else orelse(vars, budget)

        return f

    def _Subscript(self, node: ast.Subscript) -> Evaluator:
        value = self.build(node.value)
        if isinstance(node.slice, ast.Slice):
            s = node.slice
            lo = self.build(s.lower) if s.lower else None
            hi = self.build(s.upper) if s.upper else None
            st = self.build(s.step) if s.step else None

            def fs(vars: Mapping[str, Any], budget: _Budget) -> Any:
                budget.charge()
                v = value(vars, budget)
                if not isinstance(v, (list, tuple, str)):
                    raise ExpressionError(f"cannot slice {_tname(v)}")
                bounds = [g(vars, budget) if g else None for g in (lo, hi, st)]
                if any(b is not None and not isinstance(b, int) for b in bounds):
                    raise ExpressionError("slice bounds must be integers")
                if bounds[2] == 0:
                    raise ExpressionError("slice step cannot be zero")
                r = v[slice(*bounds)]
                budget.charge(len(r) // 64)
                return r

            return fs
        index = self.build(node.slice)

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge()
            v = value(vars, budget)
            i = index(vars, budget)
            if isinstance(v, dict):
                try:
                    return v[i]
                except KeyError:
                    raise ExpressionError(f"key {i!r} not found") from None
                except TypeError:
                    raise ExpressionError(f"a {_tname(i)} cannot be a dict key") from None
            if isinstance(v, (list, tuple, str)):
                if not isinstance(i, int):
                    raise ExpressionError(f"list index must be an integer, got {_tname(i)}")
                try:
                    return v[i]
                except IndexError:
                    raise ExpressionError(f"index {i} out of range (length {len(v)})") from None
            raise ExpressionError(f"cannot index {_tname(v)}")

        return f

    def _Call(self, node: ast.Call) -> Evaluator:
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCS:
            if isinstance(node.func, ast.Name):
                raise ExpressionError(
                    f"calling {node.func.id!r} is not allowed; functions: {', '.join(FUNCTIONS)}"
                )
            raise _refuse("calling anything but a built-in function")
        if node.keywords:
            raise _refuse("keyword arguments")
        fn = _FUNCS[node.func.id]
        args = [self.build(a) for a in node.args]

        def f(vars: Mapping[str, Any], budget: _Budget) -> Any:
            budget.charge()
            return fn(budget, *[a(vars, budget) for a in args])

        return f


def parse_expression(text: Any) -> Expression:
    """Parse and check one expression; raises :class:`ExpressionError` naming the problem.

    Parsed expressions are immutable, so equal texts share one (cached) result.
    """
    if not isinstance(text, str):
        raise ExpressionError(f"an expression must be text, got {_tname(text)}")
    return _parse_cached(text)


@lru_cache(maxsize=4096)
def _parse_cached(text: str) -> Expression:
    if len(text) > MAX_LENGTH:
        raise ExpressionError(f"expression longer than {MAX_LENGTH} characters ({len(text)})")
    if not text.strip():
        raise ExpressionError("empty expression")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExpressionError(f"syntax error: {e.msg}", text) from None
    except (RecursionError, MemoryError, ValueError) as e:
        raise ExpressionError(f"cannot parse: {type(e).__name__}", text) from None
    b = _Builder()
    try:
        fn = b.build(tree.body)
    except ExpressionError as e:
        e.expression = text
        raise
    return Expression(text, frozenset(b.names), fn)


# --------------------------------------------------------------------------- templates

_PLACEHOLDER = re.compile(r"\{\{|\}\}|\{([^{}]*)\}|[{}]")


class Template:
    """Text with ``{expr}`` placeholders (``{{``/``}}`` for literal braces)."""

    __slots__ = ("source", "parts", "names")

    def __init__(self, source: str, parts: list[str | Expression]):
        self.source = source
        self.parts = parts
        self.names = frozenset().union(*(p.names for p in parts if isinstance(p, Expression)))

    def render(self, variables: Mapping[str, Any]) -> str:
        """The text with every placeholder replaced by its value."""
        out = []
        total = 0
        for p in self.parts:
            s = p if isinstance(p, str) else to_text(p.evaluate(variables))
            total += len(s)
            if total > MAX_SIZE:
                raise ExpressionError(f"message longer than {MAX_SIZE} characters", self.source)
            out.append(s)
        return "".join(out)


def parse_template(text: Any) -> Template:
    """Parse text with ``{expr}`` placeholders; raises :class:`ExpressionError`."""
    if not isinstance(text, str):
        raise ExpressionError(f"a message must be text, got {_tname(text)}")
    if len(text) > 10 * MAX_LENGTH:
        raise ExpressionError(f"message longer than {10 * MAX_LENGTH} characters")
    parts: list[str | Expression] = []
    pos = 0
    for m in _PLACEHOLDER.finditer(text):
        if m.start() > pos:
            parts.append(text[pos:m.start()])
        tok = m.group(0)
        if tok == "{{":
            parts.append("{")
        elif tok == "}}":
            parts.append("}")
        elif tok in ("{", "}"):
            raise ExpressionError(f"unmatched {tok!r} at character {m.start()} (write {tok * 2})",
                                  text)
        else:
            parts.append(parse_expression(m.group(1)))
        pos = m.end()
    if pos < len(text):
        parts.append(text[pos:])
    return Template(text, parts)
