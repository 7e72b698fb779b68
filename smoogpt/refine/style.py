"""Motion-guided stylization: the style encoder and the zero-initialised adapter branch.

    encoder = StyleEncoder(FEATURE_DIM, width=128, style_dim=128)
    s = encoder(x_norm, mask)                  # (B, T, 263) normalised, (B, T) → (B, 128)
    adapter = StyleAdapter(width=192, style_dim=128, hidden=96, blocks=4)
    h = h + adapter.branch[i](h, s)            # after denoiser block i

Style encoder: three 1-D convolutions (kernel 5, the last two with stride 2, so a window
of about 1 s of motion feeds each output) over the normalised 263-d features of the
reference motion, then masked mean and standard-deviation pooling over time. The pooling
makes it take a reference of any length, and the standard deviation carries what a
single mean cannot: how much the arms swing, how much the torso bobs — the
high-frequency detail the paper says is lost when a style motion is turned into text.

Adapter (SMooDi-like, lighter): one side branch per denoiser block,
r = W_out · SiLU(W_h · LN(h) + W_s · s), added to that block's output. W_out starts at
zero, so a fresh adapter leaves the base head exactly unchanged, and the branch is skipped
altogether when no style is given. The base head is frozen while the adapter trains, so
"no style" keeps meaning the base head, which classifier-free guidance uses as its
unconditional branch: ε = ε_base + w · (ε_style − ε_base).
"""

from __future__ import annotations

import torch
from torch import nn


class StyleEncoder(nn.Module):
    """Normalised features (B, T, C) with mask (B, T) → style vectors (B, style_dim)."""

    def __init__(self, in_dim: int, width: int, style_dim: int):
        super().__init__()
        self.convs = nn.ModuleList([
            nn.Conv1d(in_dim, width, 5, padding=2),
            nn.Conv1d(width, width, 5, stride=2, padding=2),
            nn.Conv1d(width, width, 5, stride=2, padding=2),
        ])
        self.out = nn.Sequential(nn.Linear(2 * width, style_dim), nn.SiLU(),
                                 nn.Linear(style_dim, style_dim))

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        h = x.transpose(1, 2)                                     # (B, C, T)
        m = torch.ones(x.shape[:2], dtype=torch.bool, device=x.device) if mask is None else mask
        for conv in self.convs:
            h = torch.nn.functional.silu(conv(h))
            if conv.stride[0] == 2:
                m = m[:, ::2]                                     # ceil(T/2), as the conv
            h = h * m[:, None].to(h.dtype)                        # padding frames stay zero
        w = m[:, None].to(h.dtype)                                # (B, 1, T')
        count = w.sum(-1).clamp_min(1.0)
        mean = (h * w).sum(-1) / count
        var = ((h - mean[..., None]) ** 2 * w).sum(-1) / count
        return self.out(torch.cat([mean, (var + 1e-6).sqrt()], dim=-1))


class AdapterBranch(nn.Module):
    """One side branch: (h (B, N, W), s (B, S)) → residual (B, N, W), zero at initialisation."""

    def __init__(self, width: int, style_dim: int, hidden: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.from_h = nn.Linear(width, hidden)
        self.from_s = nn.Linear(style_dim, hidden)
        self.zero_out = nn.Linear(hidden, width)
        nn.init.zeros_(self.zero_out.weight)
        nn.init.zeros_(self.zero_out.bias)

    def forward(self, h: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        return self.zero_out(torch.nn.functional.silu(self.from_h(self.norm(h)) + self.from_s(s)[:, None]))


class StyleAdapter(nn.Module):
    """The style encoder plus one AdapterBranch per denoiser block."""

    def __init__(self, feature_dim: int, encoder_width: int, style_dim: int, width: int,
                 hidden: int, blocks: int):
        super().__init__()
        self.encoder = StyleEncoder(feature_dim, encoder_width, style_dim)
        self.branch = nn.ModuleList([AdapterBranch(width, style_dim, hidden) for _ in range(blocks)])
