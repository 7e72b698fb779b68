"""Refinement of decoded part latents: the diffusion head and the motion-guided style adapter.

    from smoogpt.refine import DiffusionHead
    head = DiffusionHead.from_pretrained("assets/diffusion")
    latents = tokenizer.latents(tokens)                          # {part: (N, d_p)} code vectors
    refined = head.refine(latents, seed=0)                        # same shapes, harmonised
    styled = head.refine(latents, seed=0, style_features=ref, guidance=1.5)   # ref (T, 263)
    features = tokenizer.decode_latents(refined)

Modules: `head` (config, denoiser, sampling with diffusers schedulers, save/load), `style`
(style encoder and the zero-initialised adapter), `latents` (unified-latent helpers on top
of the part tokenizer), `corruption` (token noise that mimics language-model errors),
`bench` (the with/without measurements).
"""

from smoogpt.refine.head import DiffusionConfig, DiffusionHead

__all__ = ["DiffusionConfig", "DiffusionHead"]
