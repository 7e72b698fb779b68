"""Benchmarks, one module per `python -m smoogpt bench <name>` command: tokenizer, lm,
diffusion, text_space (with separation), reason, fidelity, and suite (`bench all`). Each
returns a JSON-able dict and renders markdown; the stage packages never import them."""
