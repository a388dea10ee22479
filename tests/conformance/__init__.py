"""Conformance suite: every concrete statement of LANGUAGE.md, section by section."""
