"""The safe expression evaluator: semantics, limits, and published sandbox escapes."""

import pytest

from interpreter.expressions import (
    MAX_LENGTH,
    ExpressionError,
    parse_expression,
    parse_template,
)

VARS = {"a": 3, "b": 4.5, "s": "hi", "l": [1, 2, 3], "d": {"k": {"x": 1}}, "t": True,
        "perc": {"objects": [{"type": "part_a"}, {"type": "part_b"}]}}


@pytest.mark.parametrize("src,value", [
    ("1 + 2 * 3", 7), ("7 // 2", 3), ("7 % 3", 1), ("2 ** 10", 1024), ("7 / 2", 3.5),
    ("-a + +a", 0), ("a < b <= 5", True), ("not t", False), ("a and s", "hi"),
    ("0 or l", [1, 2, 3]), ("'big' if a > 2 else 'small'", "big"), ("l[-1]", 3),
    ("d['k']['x']", 1), ("l[1:]", [2, 3]), ("[a, s]", [3, "hi"]), ("{'n': a}", {"n": 3}),
    ("len(perc['objects'])", 2), ("perc['objects'][1]['type']", "part_b"),
    ("min(l) + max(3, 9)", 10), ("abs(-2)", 2), ("round(2.567, 1)", 2.6), ("int('12')", 12),
    ("float(a)", 3.0), ("str(a) + s", "3hi"), ("sum(l)", 6), ("any([0, 1])", True),
    ("all(l)", True), ("2 in l", True), ("'x' not in s", True), ("None is None", True),
    ("s * 2", "hihi"), ("l + [4]", [1, 2, 3, 4]), ("true and not false", True),
])
def test_values(src, value):
    assert parse_expression(src).evaluate(VARS) == value


def test_names_are_the_variables_read():
    assert parse_expression("a + len(l) if t else d['k']").names == {"a", "l", "t", "d"}


@pytest.mark.parametrize("src", [
    # attribute access and dunder walks
    "().__class__.__bases__[0].__subclasses__()",
    "a.__class__", "s.upper()", "l.append(1)", "[].__class__.__mro__",
    "__builtins__", "__import__('os').system('true')", "_private",
    # format-string tricks
    "'{0.__class__}'.format(1)", "'%s' % a", "f'{a}'", "f'{a.__class__}'",
    # generator frames, comprehensions, lambdas, walrus
    "(x for x in ()).gi_frame", "[x for x in l]", "{x: 1 for x in l}", "{x for x in l}",
    "lambda: 1", "(y := 1)", "sum(x for x in l)",
    # calls of anything that is not whitelisted
    "eval('1')", "exec('1')", "open('/etc/passwd')", "getattr(a, 'real')", "type(a)",
    "globals()", "vars()", "dir()", "print(1)", "len(l, key=1)", "min(*l)", "{**d}",
    # other syntax
    "a; b", "import os", "a = 1", "yield a", "await a", "~a", "a << 2", "a @ b", "b'x'",
    "{1, 2}", "",
])
def test_refused(src):
    with pytest.raises(ExpressionError):
        parse_expression(src).evaluate(VARS)


@pytest.mark.parametrize("src", [
    "9**9**9", "10**100000", "2**4097", "(10**1000) * (10**4000)", "'a' * 10**9",
    "[0] * 10**6", "s * 1000000", "'x' * 99999 + 'y' * 99999", "int('9' * 5000)",
    "str(10**4000)",
])
def test_blowups_are_refused_before_computing(src):
    with pytest.raises(ExpressionError):
        parse_expression(src).evaluate(VARS)


def test_nested_growth_is_bounded_across_assignments():
    # Each value is built by one expression from the previous one, as a chain of
    # SetVariable nodes could: sharing makes the printed size explode, so it is refused.
    v = {"v1": list(range(1000))}
    v["v2"] = parse_expression("[v1, v1, v1, v1, v1, v1, v1, v1, v1, v1]").evaluate(v)
    with pytest.raises(ExpressionError, match="too large"):
        parse_expression("[v2, v2, v2, v2, v2, v2, v2, v2, v2, v2, v2]").evaluate(v)
    with pytest.raises(ExpressionError, match="too large"):
        parse_expression("[v2] * 11").evaluate(v)
    with pytest.raises(ExpressionError, match="too large"):
        parse_expression("{'a': v2, 'b': v2, 'c': [v2, v2, v2, v2, v2, v2, v2, v2, v2]}"
                         ).evaluate(v)


def test_length_and_depth_limits():
    with pytest.raises(ExpressionError, match="longer than"):
        parse_expression("1+" * (MAX_LENGTH // 2) + "1")
    with pytest.raises(ExpressionError, match="deeper"):
        parse_expression("-" * 40 + "1")
    with pytest.raises(ExpressionError, match="deeper"):
        parse_expression("[" * 40 + "]" * 40)
    with pytest.raises(ExpressionError):
        parse_expression("(" * 300 + "1" + ")" * 300)  # Python's own parser limit
    assert parse_expression("(((((1)))))").evaluate({}) == 1


def test_step_budget_stops_long_evaluations():
    big = {"l": list(range(90_000))}
    e = parse_expression("sum(l) + sum(l) + sum(l) + len(l) + max(l) + min(l)")
    with pytest.raises(ExpressionError, match="budget"):
        e.evaluate(big, max_steps=100_000)
    assert e.evaluate(big, max_steps=10_000_000) > 0


@pytest.mark.parametrize("src,msg", [
    ("missing + 1", "not set"), ("1 / 0", "division by zero"), ("l[10]", "out of range"),
    ("d['nope']", "not found"), ("s + 1", "cannot add"), ("l < 1", "cannot compare"),
    ("min([])", "empty"), ("a[0]", "cannot index"),
])
def test_runtime_errors_are_clear(src, msg):
    with pytest.raises(ExpressionError, match=msg):
        parse_expression(src).evaluate(VARS)


def test_errors_name_the_expression():
    with pytest.raises(ExpressionError) as ei:
        parse_expression("l[99]").evaluate(VARS)
    assert "l[99]" in str(ei.value)


def test_templates():
    t = parse_template("a={a} {{literal}} first={perc['objects'][0]['type']}")
    assert t.render(VARS) == "a=3 {literal} first=part_a"
    assert t.names == {"a", "perc"}
    assert parse_template("{l} {t} {None}").render(VARS) == "[1, 2, 3] true null"
    for bad in ["{a", "a}", "{a.__class__}", "{}"]:
        with pytest.raises(ExpressionError):
            parse_template(bad)
