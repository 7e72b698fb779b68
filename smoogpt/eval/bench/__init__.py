"""Benchmarks, one module per `python -m smoogpt bench <name>` command: tokenizer, lm,
diffusion, describer, evaluators, render, text_space (with its report and separation), reason,
fidelity, and suite (`bench all`, with its latency and report); report.py writes them all. Each
returns a JSON-able dict and renders markdown; the stage packages never import them."""
