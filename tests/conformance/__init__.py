"""Conformance suite: every concrete statement of docs/language.md, section by section."""
