"""Benchmark of the part tokenizer: reconstruction error, codebook use and speed.

    tok = PartTokenizer.from_pretrained("assets/tokenizer")
    results = benchmark_tokenizer(tok)            # test and heldout_test splits
    print(to_markdown(results))

Every take is encoded and decoded on its own (batch 1, as at inference), cropped to its
length, and joints are recovered with `joints_from_features` from the original and the
reconstructed features. Reported per split:
- `mpjpe_mm`: mean per-joint position error (mm) over all frames and joints, `global`
  (including the integrated root trajectory) and `root_aligned` (each frame's pelvis
  subtracted from both); `per_part` means over each part's joints (PART_JOINTS). The root
  part is only the pelvis, so it has no root-aligned value.
- `codebook_usage`: share of each part's codes that occur at least once in the split.
- `perplexity`: exp(entropy) of each part's code histogram on the split.
- `root_speed_error_mps` and `heading_error_deg`: over consecutive 4-s windows of every
  take (a take shorter than 4 s is one window), the mean absolute difference of the mean
  horizontal root speed and of the heading change across the window, original against
  reconstruction: the drift a style's speed and direction suffer.
- `encode_decode_ms_per_second_of_motion` and `realtime_factor` (seconds of motion per
  second of compute): wall time of encode + decode only, on this machine, in this run.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from smoogpt.motion.representation import joints_from_features, root_trajectory
from smoogpt.skeleton import FPS, PART_JOINTS, PART_NAMES
from smoogpt.tokenizer.model import PartTokenizer

TARGETS = {"global_mm_test": 60.0, "root_aligned_mm_test": 25.0, "arms_root_aligned_mm_test": 30.0,
           "global_mm_heldout": 90.0, "root_speed_error_mps": 0.05, "codebook_usage_min": 0.5,
           "realtime_factor": 100.0}
WINDOW_S = 4.0
ARM_PARTS = ("left_arm", "right_arm")


def window_errors(reference: np.ndarray, estimate: np.ndarray) -> tuple[list[float], list[float]]:
    """(|root speed difference| m/s, |heading change difference| degrees) per 4-s window of
    two feature arrays (T, 263) of one take."""
    heading_r, root_r = root_trajectory(reference)
    heading_e, root_e = root_trajectory(estimate)
    width = int(WINDOW_S * FPS)
    starts = range(0, max(1, len(reference) - width + 1), width)
    speeds, headings = [], []
    for start in starts:
        end = min(len(reference), start + width) - 1
        seconds = max(end - start, 1) / FPS

        def speed(root):
            steps = np.diff(root[start:end + 1, [0, 2]], axis=0)
            return np.linalg.norm(steps, axis=-1).sum() / seconds

        speeds.append(abs(speed(root_r) - speed(root_e)))
        turn_r = heading_r[end] - heading_r[start]
        turn_e = heading_e[end] - heading_e[start]
        headings.append(abs(float(np.degrees(turn_r - turn_e))))
    return speeds, headings


def _root_aligned(joints: np.ndarray) -> np.ndarray:
    return joints - joints[:, :1]


@torch.no_grad()
def evaluate_split(tokenizer: PartTokenizer, takes: list[np.ndarray]) -> dict:
    """Metrics of one split: `takes` are unnormalised feature arrays (T, 263)."""
    if not takes:
        raise ValueError("no takes to evaluate")
    tokenizer.eval()
    err_global, err_aligned = [], []          # each (T, 22) per take, mm
    counts = {p: np.zeros(tokenizer.config.codebook_sizes[p], dtype=np.int64) for p in PART_NAMES}
    coding_s = 0.0
    frames = 0
    speed_errors, heading_errors = [], []
    for features in takes:
        features = np.asarray(features, dtype=np.float32)
        t0 = time.perf_counter()
        tokens = tokenizer.encode(features)
        recon = tokenizer.decode(tokens, length=len(features)).cpu().numpy()
        coding_s += time.perf_counter() - t0
        frames += len(features)
        for part in PART_NAMES:
            counts[part] += np.bincount(tokens[part].cpu().numpy(), minlength=len(counts[part]))
        ref, est = joints_from_features(features), joints_from_features(recon)
        speeds, headings = window_errors(features.astype(np.float64), recon.astype(np.float64))
        speed_errors += speeds
        heading_errors += headings
        err_global.append(np.linalg.norm(ref - est, axis=-1) * 1000.0)
        err_aligned.append(np.linalg.norm(_root_aligned(ref) - _root_aligned(est), axis=-1) * 1000.0)
    err_global_all = np.concatenate(err_global)      # (ΣT, 22)
    err_aligned_all = np.concatenate(err_aligned)
    seconds = frames / FPS
    usage, perplexity = {}, {}
    for part, c in counts.items():
        p = c / c.sum()
        usage[part] = float((c > 0).mean())
        perplexity[part] = float(np.exp(-(p[p > 0] * np.log(p[p > 0])).sum()))
    ms_per_second = 1000.0 * coding_s / seconds
    return {
        "takes": len(takes), "frames": frames, "seconds": round(seconds, 2),
        "mpjpe_mm": {
            "root_aligned": float(err_aligned_all.mean()),
            "global": float(err_global_all.mean()),
            "per_part": {
                "root_aligned": {p: float(err_aligned_all[:, list(PART_JOINTS[p])].mean())
                                 for p in PART_NAMES if p != "root"},
                "global": {p: float(err_global_all[:, list(PART_JOINTS[p])].mean())
                           for p in PART_NAMES},
            },
        },
        "root_speed_error_mps": float(np.mean(speed_errors)),
        "heading_error_deg": float(np.mean(heading_errors)),
        "windows": len(speed_errors),
        "codebook_usage": usage,
        "perplexity": perplexity,
        "encode_decode_ms_per_second_of_motion": ms_per_second,
        "realtime_factor": 1000.0 / ms_per_second,
    }


def benchmark_tokenizer(tokenizer: PartTokenizer, cache_dir=None,
                        splits: tuple[str, ...] = ("test", "heldout_test")) -> dict:
    """Evaluate on the dataset's splits; → {"splits": {split: metrics}, "targets": {...}}."""
    from smoogpt.data import load_takes

    results = {"splits": {}, "torch_threads": torch.get_num_threads(),
               "device": str(tokenizer.device)}
    for split in splits:
        results["splits"][split] = evaluate_split(
            tokenizer, [t.features for t in load_takes(split, cache_dir=cache_dir)])
    if "test" in results["splits"]:
        results["targets"] = check_targets(results["splits"])
    return results


def check_targets(splits: dict) -> dict:
    """{target name: {"target", "value", "met"}} of the issue's tokenizer targets."""
    test = splits["test"]
    arms = max(test["mpjpe_mm"]["per_part"]["root_aligned"][p] for p in ARM_PARTS)
    values = {
        "global_mm_test": (test["mpjpe_mm"]["global"], "<="),
        "root_aligned_mm_test": (test["mpjpe_mm"]["root_aligned"], "<="),
        "arms_root_aligned_mm_test": (arms, "<="),
        "root_speed_error_mps": (test["root_speed_error_mps"], "<="),
        "codebook_usage_min": (min(test["codebook_usage"].values()), ">="),
        "realtime_factor": (test["realtime_factor"], ">="),
    }
    if "heldout_test" in splits:
        values["global_mm_heldout"] = (splits["heldout_test"]["mpjpe_mm"]["global"], "<=")
    out = {}
    for name, (value, sense) in values.items():
        target = TARGETS[name]
        out[name] = {"target": f"{sense} {target}", "value": value,
                     "met": bool(value <= target if sense == "<=" else value >= target)}
    return out


def to_markdown(results: dict) -> str:
    """A markdown report of `benchmark_tokenizer` results: one column per split."""
    splits = list(results["splits"])
    rows = [("takes / seconds", lambda m: f"{m['takes']} / {m['seconds']:.0f}"),
            ("MPJPE root-aligned (mm)", lambda m: f"{m['mpjpe_mm']['root_aligned']:.1f}"),
            ("MPJPE global (mm)", lambda m: f"{m['mpjpe_mm']['global']:.1f}")]
    for part in PART_NAMES:
        rows.append((f"MPJPE {part} (mm, aligned / global)", lambda m, p=part: (
            f"{m['mpjpe_mm']['per_part']['root_aligned'].get(p, float('nan')):.1f} / "
            f"{m['mpjpe_mm']['per_part']['global'][p]:.1f}").replace("nan", "–")))
    for part in PART_NAMES:
        rows.append((f"codebook usage / perplexity {part}", lambda m, p=part: (
            f"{100 * m['codebook_usage'][p]:.0f}% / {m['perplexity'][p]:.0f}")))
    rows.append(("root speed error over 4-s windows (m/s)", lambda m: f"{m['root_speed_error_mps']:.3f}"))
    rows.append(("heading error over 4-s windows (degrees)", lambda m: f"{m['heading_error_deg']:.1f}"))
    rows.append(("encode+decode ms per s of motion",
                 lambda m: f"{m['encode_decode_ms_per_second_of_motion']:.2f}"))
    rows.append(("× real time", lambda m: f"{m['realtime_factor']:.0f}"))
    lines = ["| metric | " + " | ".join(splits) + " |", "|---|" + "---|" * len(splits)]
    for name, fmt in rows:
        lines.append(f"| {name} | " + " | ".join(fmt(results["splits"][s]) for s in splits) + " |")
    if "targets" in results:
        lines += ["", "| target | value | met |", "|---|---:|---|"]
        for name, t in results["targets"].items():
            lines.append(f"| {name.replace('_', ' ')} {t['target']} | {t['value']:.3g} | "
                         f"{'yes' if t['met'] else '**no**'} |")
    return "\n".join(lines) + "\n"
