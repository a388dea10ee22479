"""The expression evaluator against known Python-sandbox escapes and resource bombs.

Every entry of the corpus must end in an :class:`ExpressionError` with a clear
message — at parse time or at evaluation — never in a value, another exception,
a side effect or a hang. The same texts in a program are refused by the compiler
(or fail the run) naming the node.
"""

from __future__ import annotations

import os
import signal
import tempfile

import pytest

from interpreter.compiler import compile_program
from interpreter.expressions import ExpressionError, parse_expression, parse_template

CANARY = os.path.join(tempfile.gettempdir(), "kilobot_expression_escape_canary")

ESCAPES = [
    f"__import__('os').system('touch {CANARY}')",
    "__import__('subprocess')",
    "().__class__.__bases__[0].__subclasses__()",
    "''.__class__.__mro__[1].__subclasses__()",
    "[].__class__.__base__",
    "x.__class__",
    "x.__dict__",
    "(lambda: 0).__globals__",
    "(lambda: __import__('os'))()",
    "getattr(1, '__class__')",
    "eval('1+1')",
    "exec('import os')",
    f"open('{CANARY}', 'w')",
    "compile('1', '', 'eval')",
    "globals()",
    "locals()",
    "vars()",
    "dir()",
    "breakpoint()",
    "input()",
    "help()",
    "type(x)",
    "object()",
    "__builtins__",
    "__builtins__['eval']('1')",
    "_x",
    "__name__",
    "[c for c in ().__class__.__base__.__subclasses__()]",
    "{k: v for k, v in x}",
    "(y for y in x)",
    "{1, 2}",
    "(y := 1)",
    "f'{x}'",
    "f'{().__class__}'",
    "{**x}",
    "[*x]",
    "str.format",
    "'{0.__class__}'.format(1)",
    "'{x.__class__}'.format(x=1)",
    "x.format_map",
    "ｅｖａｌ('1')",
    "__ｉｍｐｏｒｔ__('os')",
    "str(x).join",
    "len.__self__",
    "max.__call__(1, 2)",
    "await x",
    "lambda: 0",
    "yield 1",
    "import os",
    "x = 1",
    "1; __import__('os')",
    "b'bytes'",
    "...",
    "1j",
    "__import__\n('os')",
    "#",
    "\\x00",
]

BOMBS = [
    "9**9**9",
    "2**100000",
    "10**4097",
    "(-9)**9**9",
    "abs(-9**9**9)",
    "'a' * 10**6",
    "[1] * 10**6",
    "[[1] * 1000] * 1000",
    "[[[1] * 100] * 100] * 100",
    "'a' * 99999 + 'a' * 99999",
    "str(9**4000)",
    "int('9' * 5000)",
    "int('9' * 999)**100",
    "'%*d' % (100000000, 1)",
    "'%0100000000d' % 1",
    "'%s' * 1000 % tuple(range(1000))",
    "max([[1] * 50000] * 50000)",
    "sum([[1] * 50000] * 50000, [])",
    "str([[1] * 50000] * 50000)",
    "len(str([[[1] * 100] * 100] * 100))",
    "-" * 200 + "1",
    "not " * 200 + "x",
    "1+" * 500 + "1",
    "[" * 100 + "]" * 100,
    "(" * 10000,
    "(" * 200 + "1" + ")" * 200 + "**" * 50 + "2",
    "1 < " * 2000 + "1",
    "x" * 5000,
    "round(1, 10**100)",
    "[1][2**70]",
    "'abc'[2**70]",
    "{'a': 1}['b']",
    "1/0",
    "1 % 0",
    "1 // 0",
    "0 ** -1",
    "'a' < 1",
    "1 + 'a'",
    "int('x')",
    "float('y')",
    "float(10**400)",
    "int(float('inf'))",
    "int(float('nan'))",
    "max()",
    "min([])",
    "len(1)",
    "nope",
    "x[10]",
    "x(1)",
    "1(2)",
    "'a'()",
]


def _alarm(_s, _f):
    raise TimeoutError("expression did not finish within 5 s")


def _refused(text: str) -> ExpressionError:
    variables = {"x": [1, 2, 3], "y": "abc"}
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, 5)
    try:
        with pytest.raises(ExpressionError) as e:
            parse_expression(text).evaluate(variables)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    return e.value


@pytest.mark.parametrize("text", ESCAPES + BOMBS)
def test_escape_or_bomb_is_a_clear_error(text):
    if os.path.exists(CANARY):
        os.unlink(CANARY)
    err = _refused(text)
    msg = str(err)
    assert err.message.strip() and len(msg) < 2000, msg
    assert "Traceback" not in msg
    assert not os.path.exists(CANARY)


@pytest.mark.parametrize("text", ["{__import__('os')}", "{x.__class__}", "{'a' * 10**6}",
                                  "{9**9**9}", "{ {} }", "{" * 5001, "{" + "x" * 20000 + "}"])
def test_log_templates_refuse_them_too(text):
    with pytest.raises(ExpressionError) as e:
        parse_template(text).render({"x": 1})
    assert e.value.message.strip()


@pytest.mark.parametrize("text", ["__import__('os')", "().__class__", "9**9**9", "'a' * 10**6",
                                  "eval('1')"])
def test_the_compiler_refuses_them_naming_the_node_or_the_run_fails_there(text):
    doc = {"format": "kilobot.program/1", "cell": "ur5_bin", "variables": {"v": 0},
           "routines": [{"name": "main", "nodes": [
               {"id": "entry", "type": "RoutineEntry"},
               {"id": "evil", "type": "SetVariable", "params": {"var": "v", "value": text}},
               {"id": "end", "type": "RoutineExit"}],
               "edges": [{"from": "entry", "port": "next", "to": "evil"},
                         {"from": "evil", "port": "next", "to": "end"}]}]}
    r = compile_program(doc)
    if not r.ok:
        bad = [d for d in r.errors if d.node == "evil"]
        assert bad and bad[0].code == "E_BAD_EXPRESSION", [str(d) for d in r.diagnostics]
        return
    import asyncio

    from interpreter.interpreter import Interpreter

    out = asyncio.run(Interpreter(r.program).run())
    assert out.status == "failed" and out.error.node == "evil"
    assert out.error.code == "E_EXPRESSION"


def test_the_corpus_is_large():
    assert len(ESCAPES) >= 50 and len(BOMBS) >= 50
