"""Parameter titles the editor's forms show: words, not identifiers."""

from __future__ import annotations

from interpreter.nodekit import param_title
from interpreter.registry import catalog


def test_titles_say_words_and_units():
    assert param_title("srv_id") == "Service id"
    assert param_title("timeout_s") == "Timeout (s)"
    assert param_title("plan_budget_s") == "Plan budget (s)"
    assert param_title("counter_var") == "Counter variable"
    assert param_title("s") == "S"  # a lone letter is a name, not a unit


def test_no_node_parameter_is_titled_like_an_identifier():
    for t in catalog()["node_types"]:
        for name, prop in t["params_schema"].get("properties", {}).items():
            title = prop.get("title", "")
            assert "Srv" not in title and not title.endswith(" S"), (t["type"], name, title)
