"""Node families: one module per family, each exposing ``NODE_TYPES`` and ``FUNCTORS``.

:func:`interpreter.registry.default_registry` registers every module found here.
"""
