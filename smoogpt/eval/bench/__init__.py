"""Benchmarks, one module per `python -m smoogpt bench <name>` command (reason so far; the
older ones still live beside this package in smoogpt/eval)."""
