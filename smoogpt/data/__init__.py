"""SMooGPT's training data: the Bandai Namco dataset and the open motion sources.

    takes = load_takes("train")                       # Bandai Namco takes (smoogpt.data.bandai)
    clips = load_open_clips(split="train")            # CMU, DeepMimic, HDM05 clips (smoogpt.data.open_sources)

One module per source (`bandai`, `cmu_iclone`, `cmu_acrnn`, `cmu_m21`, `cmu_expmap`,
`deepmimic`, `hdm05`); each turns its files into the same record: 20 fps HumanML3D
features (T, 263), canonical joints, a content label and its provenance. The readers of
the file formats live in `smoogpt.motion` (so user uploads use them too).
"""

from smoogpt.data.bandai import (ARCHIVES, GAIT_CONTENTS, GAIT_ID_SEPARATOR, GAIT_SPLITS, GAIT_VARIANTS,
                                 HELDOUT_STYLES, LOCOMOTION_CONTENTS, MANIFEST_VERSION, SPLITS,
                                 DatasetMissingError, Take, TakeInfo, assign_splits, build_dataset,
                                 dataset_stats, default_cache_dir, default_source_dir, gait_variant_id,
                                 gait_variant_takes, load_manifest, load_normalizer, load_takes,
                                 parse_gait_variant_id, take_infos)
from smoogpt.data.open_sources import (OPEN_SOURCES, OPEN_SPLITS, OpenClip, build_open_sources,
                                       default_open_cache_dir, load_open_clips, open_manifest)

__all__ = [
    "ARCHIVES", "GAIT_CONTENTS", "GAIT_ID_SEPARATOR", "GAIT_SPLITS", "GAIT_VARIANTS", "HELDOUT_STYLES",
    "LOCOMOTION_CONTENTS", "MANIFEST_VERSION", "SPLITS", "DatasetMissingError", "Take", "TakeInfo",
    "assign_splits", "build_dataset", "dataset_stats", "default_cache_dir", "default_source_dir",
    "gait_variant_id", "gait_variant_takes", "load_manifest", "load_normalizer", "load_takes",
    "parse_gait_variant_id", "take_infos",
    "OPEN_SOURCES", "OPEN_SPLITS", "OpenClip", "build_open_sources", "default_open_cache_dir",
    "load_open_clips", "open_manifest",
]
