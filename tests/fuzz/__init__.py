"""Seeded mutation fuzzer of every input polarinterp reads (see :mod:`fuzz.harness`)."""
