"""The unified latent: the six part latent streams side by side, and the clean target.

    z = unify(part_latents, code_dims)          # {part: (B, N, d_p)} → (B, N, Σ d_p)
    parts = split(z, code_dims)                 # and back, in PART_NAMES order
    target = encoder_latents(tokenizer, feats)  # {part: (B, N, d_p)} pre-quantisation

The clean target of the diffusion head is the part encoders' output *before* quantisation
(z_e), not the code vectors of the motion's own tokens: the decoders read it well (on val
takes it decodes to 16.3 mm root-aligned MPJPE against 17.8 mm for the quantised codes, and
38 mm against 48 mm globally), so the head can undo part of the quantisation error as well
as the token errors, and the decoders still see vectors from the space they were trained
on (z_e lies close to the codebook through the commitment loss).
"""

from __future__ import annotations

import numpy as np
import torch

from smoogpt.errors import InputError
from smoogpt.motion.parts import split_parts
from smoogpt.skeleton import PART_NAMES


def unify(latents: dict, code_dims: dict[str, int]) -> torch.Tensor:
    """{part: (..., N, d_p)} → (..., N, Σ d_p), parts in PART_NAMES order."""
    if not isinstance(latents, dict) or set(latents) != set(PART_NAMES):
        got = sorted(latents) if isinstance(latents, dict) else type(latents).__name__
        raise InputError(f"latents must be a dict with the six parts {list(PART_NAMES)}, got {got}")
    pieces = []
    for part in PART_NAMES:
        z = torch.as_tensor(latents[part])
        if z.ndim < 2 or z.shape[-1] != code_dims[part]:
            raise InputError(f"latents[{part!r}] must have shape (..., N, {code_dims[part]}), "
                             f"got {tuple(z.shape)}")
        pieces.append(z.float())
    shapes = {tuple(z.shape[:-1]) for z in pieces}
    if len(shapes) != 1:
        raise InputError(f"the six latent streams must share batch and length, got {sorted(shapes)}")
    if pieces[0].shape[-2] == 0:
        raise InputError("latent streams are empty")
    return torch.cat([p.to(pieces[0].device) for p in pieces], dim=-1)


def split(unified: torch.Tensor, code_dims: dict[str, int]) -> dict[str, torch.Tensor]:
    """(..., N, Σ d_p) → {part: (..., N, d_p)}: the inverse of `unify`."""
    sizes = [code_dims[p] for p in PART_NAMES]
    if unified.shape[-1] != sum(sizes):
        raise InputError(f"unified latent has {unified.shape[-1]} channels, expected {sum(sizes)}")
    return dict(zip(PART_NAMES, torch.split(unified, sizes, dim=-1)))


@torch.no_grad()
def encoder_latents(tokenizer, features) -> dict[str, torch.Tensor]:
    """Unnormalised features (T, 263) or (B, T, 263) → the part encoders' pre-quantisation
    output {part: (N, d_p) or (B, N, d_p)}, N = ceil(T / r), with the tokenizer's padding."""
    x = torch.as_tensor(np.asarray(features) if not torch.is_tensor(features) else features)
    batched = x.ndim == 3
    x, _ = tokenizer._as_features(x)
    parts = split_parts(tokenizer.pad_to_multiple(tokenizer.normalize(x)))
    z = tokenizer.vqvae.encoder({p: parts[p].transpose(1, 2) for p in PART_NAMES})
    out = {p: z[p].transpose(1, 2) for p in PART_NAMES}
    return out if batched else {p: v[0] for p, v in out.items()}
