"""SMooGPT: stylized human motion generation through body-part text.

The package reads top to bottom along the data flow:
skeleton → motion (representation, BVH, retargeting, parts, kinematic measurements) → text
(describer, lexicon, claims, grounding, corpus) → tokenizer (part VQ-VAEs) → lm → memory
(part-motion retrieval) → refine (diffusion head, pace, constraints) → pipeline → eval
(metrics, evaluators, methods; eval/bench: the benchmarks). render (skeleton videos,
filmstrips) depends on the skeleton alone, and train holds the training loops. Nothing in
here imports gradio or parses command lines; `smoogpt.cli` and `app.py` sit on top.
"""

__version__ = "0.1.0"


def __getattr__(name: str):
    # `smoogpt.SMooGPT` without importing torch and transformers for `import smoogpt` alone
    if name in ("SMooGPT", "Generation", "GenerationConfig", "Stylization", "PartTexts"):
        from smoogpt import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module 'smoogpt' has no attribute {name!r}")


__all__ = ["SMooGPT", "Generation", "Stylization", "PartTexts", "__version__"]
