"""Helpers for the project's own tests and benchmarks (hostile inputs for the loaders, :mod:`.fuzz`).

Nothing the toolkit runs imports this package (``tests/test_layout.py`` checks it); it ships so that
``benchmarks/`` and a user's own test suite can use the same fuzzers.
"""
