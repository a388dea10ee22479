"""docs/language.md §2: expressions (the allowed subset, forbidden constructs, limits) and poses."""

import pytest

from interpreter.compiler import compile_program
from interpreter.expressions import ExpressionError, parse_expression, parse_template
from tests.conformance.helpers import find, main, program, routine, run

VARS = {"n": 7, "l": [3, 1, 2], "d": {"key": "v", "k2": [10, 20]}, "s": "ab", "t": True,
        "f": False}

ALLOWED = [
    ("42", 42), ("-1.5", -1.5), ("'text'", "text"), ("True", True), ("None", None),
    ("[1, 2, [3]]", [1, 2, [3]]), ("{'a': 1, 'b': [n]}", {"a": 1, "b": [7]}),
    ("n", 7), ("n + 1", 8), ("n - 10", -3), ("n * 2", 14), ("n / 2", 3.5), ("n // 2", 3),
    ("n % 4", 3), ("2 ** 10", 1024), ("s + 'c'", "abc"), ("l + [4]", [3, 1, 2, 4]),
    ("n == 7", True), ("n != 7", False), ("n < 8", True), ("n <= 6", False), ("n > 6", True),
    ("n >= 8", False), ("1 < n < 10", True),
    ("t and f", False), ("t or f", True), ("not f", True),
    ("'big' if n > 5 else 'small'", "big"),
    ("l[0]", 3), ("l[-1]", 2), ("d['key']", "v"), ('d["k2"][1]', 20),
    ("len(l)", 3), ("min(l)", 1), ("max(3, 9, 4)", 9), ("abs(-n)", 7), ("round(2.567, 2)", 2.57),
    ("int('12')", 12), ("float('2.5')", 2.5), ("str(n)", "7"), ("sum(l)", 6),
    ("any([f, t])", True), ("all([t, f])", False),
]

FORBIDDEN = [
    "d.key", "n.__class__", "lambda: 1", "[x for x in l]", "{x: 1 for x in l}",
    "{x for x in l}", "(x for x in l)", "print(n)", "open('f')", "__import__('os')",
    "eval('1')", "getattr(d, 'x')", "sorted(l)", "l[0](1)", "(y := 1)", "1 +", "import os",
    "n; n", "",
]


@pytest.mark.parametrize("text,value", ALLOWED, ids=[a for a, _ in ALLOWED])
def test_allowed_construct_evaluates(text, value):
    assert parse_expression(text).evaluate(VARS) == value


@pytest.mark.parametrize("text", FORBIDDEN)
def test_forbidden_construct_is_refused(text):
    with pytest.raises(ExpressionError):
        parse_expression(text)


def _branch(cond):
    return main(["e:RoutineEntry", ("b", "Branch", {"condition": cond}), "x:RoutineExit"],
                ["e.next>b", "b.true>x", "b.false>x"], variables={"n": 1, "l": [1], "d": {}})


@pytest.mark.parametrize("text", [t for t in FORBIDDEN if t])
def test_forbidden_construct_is_a_compile_error_naming_routine_and_node(text):
    (d,) = find(_branch(text), "E_BAD_EXPRESSION")
    assert (d.severity, d.routine, d.node) == ("error", "main", "b")


@pytest.mark.parametrize("node", [
    ("s", "SetVariable", {"var": "v", "value": "d.x"}),
    ("s", "Log", {"message": "value {lambda: 1}"}),
])
def test_expressions_in_set_variable_and_log_are_checked(node):
    prog = main(["e:RoutineEntry", node, "x:RoutineExit"], ["e.next>s", "s.next>x"],
                variables={"d": {}})
    (d,) = find(prog, "E_BAD_EXPRESSION")
    assert (d.routine, d.node) == ("main", "s")


def test_bad_expression_in_a_second_routine_names_it():
    sub = routine("sub", ["e:RoutineEntry", ("b", "Branch", {"condition": "x.y"}),
                          "x:RoutineExit"], ["e.next>b", "b.true>x", "b.false>x"])
    prog = program(routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "sub"}),
                                    "x:RoutineExit"], ["e.next>i", "i.done>x"]), sub)
    (d,) = find(prog, "E_BAD_EXPRESSION")
    assert (d.routine, d.node) == ("sub", "b")


def test_length_limit_is_1000_characters():
    text = "n" + " + n" * 249  # 997 characters
    text += " +n"  # 1000
    assert len(text) == 1000
    assert parse_expression(text).evaluate({"n": 1}) == 251
    with pytest.raises(ExpressionError, match="longer than 1000"):
        parse_expression(text + " ")
    assert find(_branch(text + " "), "E_BAD_EXPRESSION")
    assert compile_program(_branch(text)).ok


@pytest.mark.parametrize("wrap", [("[", "]"), ("-", ""), ("abs(", ")"), ("{'k': ", "}")])
def test_depth_limit_is_32_levels(wrap):
    a, b = wrap
    assert parse_expression(a * 32 + "1" + b * 32) is not None
    with pytest.raises(ExpressionError, match="deeper than 32"):
        parse_expression(a * 33 + "1" + b * 33)
    assert find(_branch(a * 33 + "1" + b * 33), "E_BAD_EXPRESSION")


def test_a_long_flat_sum_is_not_nesting():
    text = " + ".join(f"l[{i % 3}]" for i in range(100))
    assert parse_expression(text).evaluate({"l": [1, 2, 3]}) == 199


def test_evaluation_never_hangs():
    with pytest.raises(ExpressionError):
        parse_expression("9 ** 9 ** 9 ** 9").evaluate({})
    with pytest.raises(ExpressionError):
        parse_expression("[0] * 10 ** 9").evaluate({})
    with pytest.raises(ExpressionError):
        parse_expression("s * 10 ** 9").evaluate({"s": "x"})


def test_log_placeholders():
    t = parse_template("n is {n}, twice {n * 2}; braces {{ok}}")
    assert t.render({"n": 3}) == "n is 3, twice 6; braces {ok}"


def test_expressions_at_run_time():
    prog = main(["e:RoutineEntry", ("s", "SetVariable", {"var": "v", "value": "[n * 2, len(l)]"}),
                 ("b", "Branch", {"condition": "v[0] > 10 and not l == []"}),
                 ("y", "SetVariable", {"var": "r", "value": "'yes'"}),
                 ("z", "SetVariable", {"var": "r", "value": "'no'"}), "x:RoutineExit"],
                ["e.next>s", "s.next>b", "b.true>y", "b.false>z", "y.next>x", "z.next>x"],
                variables={"n": 7, "l": [1, 2]})
    res = run(prog)
    assert res["variables"] == {"n": 7, "l": [1, 2], "v": [14, 2], "r": "yes"}


def _plan_pose(target):
    p = routine("p", ["e:PlanRoutineEntry", ("m", "MovePose", {"target": target}),
                      "x:RoutineExit"], ["e.next>m", "m.next>x"], kind="plan")
    return program(routine("main", ["e:RoutineEntry", ("i", "RoutineInvoke", {"routine": "p"}),
                                    "x:RoutineExit"], ["e.next>i", "i.done>x",
                                                       "i.PlanFailure>x"]), p)


def test_a_pose_is_position_and_unit_quaternion_wxyz():
    good = {"position": [0.4, 0.1, 0.3], "orientation": [0.0, 1.0, 0.0, 0.0]}
    assert compile_program(_plan_pose(good)).ok
    for bad in ({"position": [0.4, 0.1], "orientation": [1, 0, 0, 0]},
                {"position": [0.4, 0.1, 0.3], "orientation": [2, 0, 0, 0]},
                {"position": [0.4, 0.1, 0.3], "orientation": [1, 0, 0]}):
        (d,) = find(_plan_pose(bad), "E_BAD_PARAM")
        assert (d.routine, d.node) == ("p", "m")
