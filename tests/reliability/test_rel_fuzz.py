"""Fuzzing the program loader and the compiler: 10,000+ random and mutated programs.

0 crashes (no exception, no ``E_INTERNAL``), 0 hangs, every error about a node
names it. ``benchmarks/soak.py --cases N`` runs the same check for longer.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from rel_fuzz import check_program, mutated_programs, random_programs

pytestmark = pytest.mark.timeout(600)


def fuzz(n: int) -> settings:
    """Settings of a fuzz run of ``n`` cases (deterministic, no example database)."""
    return settings(max_examples=n, deadline=None, database=None, derandomize=True,
                    suppress_health_check=list(HealthCheck))


stats = {"random": 0, "mutated": 0, "accepted": 0}


@fuzz(6000)
@given(random_programs)
def test_random_programs_never_crash_and_every_error_names_its_node(doc):
    out = check_program(doc)
    stats["random"] += 1
    stats["accepted"] += out["ok"]


@fuzz(4500)
@given(mutated_programs)
def test_mutated_samples_never_crash_and_every_error_names_its_node(doc):
    out = check_program(doc)
    stats["mutated"] += 1
    stats["accepted"] += out["ok"]


def test_the_fuzzers_reached_10000_cases_and_some_programs_compiled():
    if stats["random"] == 0 or stats["mutated"] == 0:
        pytest.skip("run with the two fuzz tests before it")
    assert stats["random"] + stats["mutated"] >= 10_000
    assert stats["accepted"] > 0  # not every case was thrown out at the door
