"""The root path decoder: the root's velocities decoded from the root's and both legs' codes.

    decoder = RootPathDecoder(code_dims, width=128, blocks=7, downsample=4)
    root = decoder.correct(codes, decoded)   # codes {part: (B, d, N)}, decoded {part: (B, d_p, 4N)}

Why: each part's decoder sees only its own codes, and 9 bits of root code per 4 frames leave
a small bias in the decoded speed that integrates into decimetres of drift over a take
(docs/tokenizer.md: with the recorded linear velocity put back, the global error falls from
77 to 34 mm). The legs' codes carry the step length and cadence that set the speed, so this
second decoder reads the code vectors of the root and both legs together with the part
decoders' root and leg output, and corrects the three channels the trajectory is integrated
from (rotation velocity, linear velocity x and z; features 0–2, the first channels of the
root part), and optionally the root height (feature 3, `channels` = 4: root-aligned joints
are measured from the decoded pelvis, so its height error is in every joint's). Its last
layer starts at zero, so an untrained one changes nothing. It is trained
with the codes frozen (`smoogpt.train.root_path`): the encoder and codebooks, and so the
meaning of every code, stay what the language model, the diffusion head and the memory
were trained on (`PartTokenizer.code_fingerprint`).

Arms and backbone are left out on purpose: when a generator composes parts from different
takes, the root should move as the legs step, not as the arms swing.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from smoogpt.skeleton import PART_DIMS

ROOT_PATH_PARTS = ("root", "left_leg", "right_leg")
CORRECTED_CHANNELS = 3        # root rotation velocity, linear velocity x, z (normalised)
# With the root height as well (feature 3): root-aligned joints are measured from the decoded
# pelvis, whose height the root part decodes on its own; the legs' decoded hips say where it is.
CHANNEL_CHOICES = (CORRECTED_CHANNELS, CORRECTED_CHANNELS + 1)


class _Block(nn.Module):
    """x + Conv1x1(GELU(DilatedConv3(GELU(x)))): keeps (B, C, T)."""

    def __init__(self, width: int, dilation: int):
        super().__init__()
        self.conv = nn.Conv1d(width, width, 3, padding=dilation, dilation=dilation)
        self.proj = nn.Conv1d(width, width, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.proj(F.gelu(self.conv(F.gelu(x))))


class RootPathDecoder(nn.Module):
    """Correction of the root's velocity channels from the codes and decodes of ROOT_PATH_PARTS.

    Dilations cycle 1, 3, 9, 27: seven blocks see about 100 frames (5 s), a few gait cycles."""

    def __init__(self, code_dims: dict[str, int], width: int, blocks: int, downsample: int,
                 channels: int = CORRECTED_CHANNELS):
        super().__init__()
        if channels not in CHANNEL_CHOICES:
            raise ValueError(f"the root path decoder corrects {CHANNEL_CHOICES} channels, got {channels}")
        self.downsample = downsample
        self.channels = channels
        in_channels = sum(code_dims[p] + PART_DIMS[p] for p in ROOT_PATH_PARTS)
        self.input = nn.Conv1d(in_channels, width, 3, padding=1)
        self.blocks = nn.Sequential(*(_Block(width, 3 ** (i % 4)) for i in range(blocks)))
        self.output = nn.Conv1d(width, channels, 1)
        nn.init.zeros_(self.output.weight)
        nn.init.zeros_(self.output.bias)

    def forward(self, codes: dict[str, torch.Tensor], decoded: dict[str, torch.Tensor]) -> torch.Tensor:
        """codes {part: (B, d_p, N)} code vectors; decoded {part: (B, dim_p, N·r)} the part
        decoders' normalised output → (B, C, N·r) correction of the root's channels 0…C−1
        (C = `channels`: the three velocities, and the root height when 4)."""
        frames = decoded[ROOT_PATH_PARTS[0]].shape[-1]
        x = torch.cat([codes[p].repeat_interleave(self.downsample, dim=-1)[..., :frames]
                       for p in ROOT_PATH_PARTS] + [decoded[p] for p in ROOT_PATH_PARTS], dim=1)
        return self.output(F.gelu(self.blocks(self.input(x))))

    def correct(self, codes: dict[str, torch.Tensor], decoded: dict[str, torch.Tensor]) -> torch.Tensor:
        """The root part's decode (B, 7, N·r) with its first `channels` channels corrected."""
        root = decoded["root"]
        delta = self(codes, decoded)
        return torch.cat([root[:, :self.channels] + delta, root[:, self.channels:]], dim=1)
