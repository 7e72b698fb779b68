"""Evaluation metrics of generated motion, as the paper reports them (plus reference ones).

    from smoogpt.eval import metrics
    top = metrics.r_precision(motion_emb, text_emb, groups=labels, seed=0)   # {1: .., 3: ..}
    metrics.mm_dist(motion_emb, text_emb), metrics.clip_score(motion_emb, text_emb)
    metrics.sra_locomotion(pred_styles, target_styles, contents)
    metrics.fs_ratio(joints)                        # (T, 22, 3) metres → share of skating frames
    mean, half = metrics.mean_confidence_interval(per_seed_values)

Content preservation (R-Precision, MM-Dist, CLIP score) is computed on embeddings of the
text–motion retrieval evaluator (`smoogpt.eval.retrieval`), style on the predictions of the
style classifier (`smoogpt.evaluators.style_classifier`), realism on joint positions (FS-Ratio,
jerk). FID and diversity are here for reference only: the paper deliberately does not
report FID, because stylisation moves the motion distribution away from the real one by
design, so a lower FID would reward ignoring the style.

Every function is plain numpy on arrays; embeddings are (N, D) with row i of the motion
array paired with row i of the text array. Accuracies and ratios are fractions in [0, 1]
(the paper prints SRA and R-Precision as percentages or fractions; multiply as needed).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy import linalg, stats
from scipy.ndimage import uniform_filter1d

from smoogpt import skeleton as sk
from smoogpt.data import LOCOMOTION_CONTENTS

# --- foot skating (GMD, Karunratanakul et al. 2023) --------------------------------------
# A foot is "in contact" when its toe joint is within 5 cm of the floor. The SMPL foot joint
# (toe base) sits 2-4 cm above the floor when the sole is flat on it, and rises past 5 cm
# within the first frames of a lift-off, so 5 cm keeps stance frames and drops swing frames.
FS_HEIGHT_THRESHOLD_M = 0.05
# A foot in contact "skates" when it slides faster than 0.5 m/s horizontally, i.e. more than
# 2.5 cm per frame at 20 fps: a planted foot moves a few mm per frame from joint jitter and
# heel-to-toe roll; walking feet in swing move at 2-5 m/s. GMD uses the same 5 cm / 2.5 cm.
FS_SPEED_THRESHOLD_MPS = 0.5
# The speed must also exceed the threshold on average over this many frames (centred), so a
# single-frame jitter spike on a planted foot is not counted (GMD's averaging window).
FS_AVERAGE_WINDOW = 5
# The toe joints (SMPL "left_foot", "right_foot"): the lowest point of each foot.
FS_FOOT_JOINTS = (sk.FOOT_JOINTS_LEFT[1], sk.FOOT_JOINTS_RIGHT[1])


def _paired(motion_emb: np.ndarray, text_emb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    motion_emb = np.asarray(motion_emb, dtype=np.float64)
    text_emb = np.asarray(text_emb, dtype=np.float64)
    if motion_emb.ndim != 2 or motion_emb.shape != text_emb.shape:
        raise ValueError(f"expected paired (N, D) embeddings, got {motion_emb.shape} and "
                         f"{text_emb.shape}")
    if len(motion_emb) == 0:
        raise ValueError("no embeddings")
    return motion_emb, text_emb


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)


# --- content preservation ---------------------------------------------------------------
def r_precision(motion_emb: np.ndarray, text_emb: np.ndarray, top_k: Sequence[int] = (1, 3),
                pool_size: int = 32, seed: int = 0, groups: Sequence | None = None
                ) -> dict[int, float]:
    """Text retrieval precision at k, HumanML3D protocol: for each motion, rank its own text
    among `pool_size - 1` distractor texts by Euclidean distance; report the share of motions
    whose own text is among the k nearest.

    motion_emb, text_emb: (N, D), row i of each is a pair.
    groups: (N,) hashable text identity per pair (e.g. the (content, style) label when texts
        are label paraphrases). Distractors are drawn from `pool_size - 1` *distinct* groups
        other than the motion's own, one pair each, so no pool holds two copies of a text.
        None: every pair is its own group.
    seed: the distractor draw is a pure function of it.
    → {k: fraction in [0, 1]}. Raises ValueError when fewer than `pool_size` groups exist.

    HumanML3D cuts a shuffled test set into batches of 32; drawing one pool per motion is
    the same statistic without its dependence on the batch cut, and lets pools skip
    duplicate texts (the label paraphrases here repeat a label across takes)."""
    motion_emb, text_emb = _paired(motion_emb, text_emb)
    n = len(motion_emb)
    group_ids = np.arange(n) if groups is None else np.unique(
        np.asarray([str(g) for g in groups]), return_inverse=True)[1]
    if len(group_ids) != n:
        raise ValueError(f"groups has {len(group_ids)} entries for {n} pairs")
    num_groups = int(group_ids.max()) + 1
    if num_groups < pool_size:
        raise ValueError(f"R-Precision with pools of {pool_size} needs at least {pool_size} "
                         f"distinct texts, got {num_groups}")
    ks = sorted({int(k) for k in top_k})
    if not ks or ks[0] < 1 or ks[-1] > pool_size:
        raise ValueError(f"top_k must lie in 1..{pool_size}, got {tuple(top_k)}")
    members = [np.flatnonzero(group_ids == g) for g in range(num_groups)]
    rng = np.random.default_rng(seed)
    hits = np.zeros(len(ks))
    for i in range(n):
        others = np.delete(np.arange(num_groups), group_ids[i])
        chosen = rng.choice(others, size=pool_size - 1, replace=False)
        distractors = np.array([members[g][rng.integers(len(members[g]))] for g in chosen])
        d_own = np.linalg.norm(motion_emb[i] - text_emb[i])
        d_other = np.linalg.norm(text_emb[distractors] - motion_emb[i], axis=1)
        rank = int((d_other < d_own).sum())   # 0 = own text is the nearest; ties favour it
        hits += np.array([rank < k for k in ks])
    return {k: float(h / n) for k, h in zip(ks, hits)}


def mm_dist(motion_emb: np.ndarray, text_emb: np.ndarray) -> float:
    """Multimodal distance: mean Euclidean distance between paired embeddings (N, D) → float."""
    motion_emb, text_emb = _paired(motion_emb, text_emb)
    return float(np.linalg.norm(motion_emb - text_emb, axis=1).mean())


def clip_score(motion_emb: np.ndarray, text_emb: np.ndarray) -> float:
    """Mean cosine similarity of paired embeddings (N, D) → float in [-1, 1]."""
    motion_emb, text_emb = _paired(motion_emb, text_emb)
    return float((_unit(motion_emb) * _unit(text_emb)).sum(1).mean())


# --- style ------------------------------------------------------------------------------
def style_recognition_accuracy(pred: Sequence[str], labels: Sequence[str]) -> float:
    """SRA: share of motions whose predicted style equals the intended one. (N,), (N,) → float."""
    pred, labels = list(pred), list(labels)
    if len(pred) != len(labels) or not pred:
        raise ValueError(f"need equally long, non-empty predictions and labels, got "
                         f"{len(pred)} and {len(labels)}")
    return float(np.mean([p == t for p, t in zip(pred, labels)]))


def sra_locomotion(pred: Sequence[str], labels: Sequence[str], contents: Sequence[str]) -> float:
    """SRA-L: SRA over the motions whose content is in `LOCOMOTION_CONTENTS` only (the paper
    reports style accuracy on locomotion, where a style shows in the gait). (N,) ×3 → float."""
    pred, labels, contents = list(pred), list(labels), list(contents)
    if not len(pred) == len(labels) == len(contents):
        raise ValueError("pred, labels and contents must be equally long")
    keep = [i for i, c in enumerate(contents) if c in LOCOMOTION_CONTENTS]
    if not keep:
        raise ValueError(f"no locomotion content among {sorted(set(contents))}")
    return style_recognition_accuracy([pred[i] for i in keep], [labels[i] for i in keep])


def confusion_matrix(pred: Sequence[str], labels: Sequence[str], names: Sequence[str]
                     ) -> np.ndarray:
    """Counts (L, L) int64: row = true label, column = predicted label, in the order of `names`."""
    index = {name: i for i, name in enumerate(names)}
    matrix = np.zeros((len(names), len(names)), dtype=np.int64)
    for p, t in zip(pred, labels):
        matrix[index[t], index[p]] += 1
    return matrix


# --- realism ----------------------------------------------------------------------------
def _joints(joints: np.ndarray, min_frames: int) -> np.ndarray:
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (sk.NUM_JOINTS, 3):
        raise ValueError(f"expected joints of shape (T, {sk.NUM_JOINTS}, 3), got {joints.shape}")
    if len(joints) < min_frames:
        raise ValueError(f"need at least {min_frames} frames, got {len(joints)}")
    return joints


def fs_ratio(joints: np.ndarray, fps: int = sk.FPS,
             height_threshold: float = FS_HEIGHT_THRESHOLD_M,
             speed_threshold: float = FS_SPEED_THRESHOLD_MPS,
             window: int = FS_AVERAGE_WINDOW, floor: float | None = None) -> float:
    """Foot-skating ratio (GMD): the share of frame steps in which a foot is on the ground
    yet slides.

    joints: (T, 22, 3) metres, Y up, T >= 2.
    A step t → t+1 skates for a foot when its toe joint (`FS_FOOT_JOINTS`) is within
    `height_threshold` of the floor at both t and t+1, and its horizontal speed exceeds
    `speed_threshold` (m/s) both on that step and on average over `window` steps centred on
    it. A step counts once if either foot skates. floor: the ground height; None takes the
    clip's lowest toe height, so a motion floating a little above or sinking below y = 0
    (generated motion often does) is measured against its own ground.
    → fraction of the T-1 steps, in [0, 1]."""
    joints = _joints(joints, 2)
    feet = joints[:, list(FS_FOOT_JOINTS)]                                # (T, 2, 3)
    ground = feet[..., 1].min() if floor is None else float(floor)
    low = feet[..., 1] - ground < height_threshold                        # (T, 2)
    contact = low[:-1] & low[1:]                                          # (T-1, 2)
    speed = np.linalg.norm(np.diff(feet[..., [0, 2]], axis=0), axis=-1) * fps  # (T-1, 2)
    average = uniform_filter1d(speed, size=min(window, len(speed)), axis=0, mode="nearest")
    skating = contact & (speed > speed_threshold) & (average > speed_threshold)
    return float(skating.any(axis=1).mean())


def jerk(joints: np.ndarray, fps: int = sk.FPS) -> float:
    """Mean magnitude of the third time derivative of joint positions (m/s³), a smoothness
    measure (lower is smoother). (T, 22, 3) metres, T >= 4 → float."""
    joints = _joints(joints, 4)
    third = np.diff(joints, n=3, axis=0) * float(fps) ** 3               # (T-3, 22, 3)
    return float(np.linalg.norm(third, axis=-1).mean())


# --- distribution (reference only) --------------------------------------------------------
def fid(real_emb: np.ndarray, gen_emb: np.ndarray) -> float:
    """Fréchet distance between Gaussians fitted to two embedding sets (N, D) and (M, D):
    |μ_r - μ_g|² + Tr(Σ_r + Σ_g - 2 (Σ_r Σ_g)^½).

    Reference only: style moves the generated distribution away from the real one on
    purpose, so FID measures "un-stylised-ness" as much as quality; the paper does not
    report it and neither should a style table."""
    real_emb = np.asarray(real_emb, dtype=np.float64)
    gen_emb = np.asarray(gen_emb, dtype=np.float64)
    if real_emb.ndim != 2 or gen_emb.ndim != 2 or real_emb.shape[1] != gen_emb.shape[1]:
        raise ValueError(f"expected (N, D) and (M, D) embeddings, got {real_emb.shape}, "
                         f"{gen_emb.shape}")
    if len(real_emb) < 2 or len(gen_emb) < 2:
        raise ValueError("FID needs at least two embeddings per set")
    mu_r, mu_g = real_emb.mean(0), gen_emb.mean(0)
    cov_r = np.cov(real_emb, rowvar=False)
    cov_g = np.cov(gen_emb, rowvar=False)
    root = linalg.sqrtm(cov_r @ cov_g)
    if not np.isfinite(root).all():
        # Near-singular products: regularise both covariances slightly (as is customary).
        eps = 1e-6 * np.eye(len(cov_r))
        root = linalg.sqrtm((cov_r + eps) @ (cov_g + eps))
    root = np.real(root)
    value = np.sum((mu_r - mu_g) ** 2) + np.trace(cov_r + cov_g - 2.0 * root)
    return float(max(value, 0.0))


def diversity(emb: np.ndarray, pairs: int = 300, seed: int = 0) -> float:
    """Mean Euclidean distance between `pairs` random pairs of distinct rows of emb (N, D),
    N >= 2 → float. Reference only (see `fid`)."""
    emb = np.asarray(emb, dtype=np.float64)
    if emb.ndim != 2 or len(emb) < 2:
        raise ValueError(f"diversity needs (N >= 2, D) embeddings, got {emb.shape}")
    rng = np.random.default_rng(seed)
    first = rng.integers(len(emb), size=pairs)
    # An offset in 1..N-1 makes the second index always differ from the first.
    second = (first + rng.integers(1, len(emb), size=pairs)) % len(emb)
    return float(np.linalg.norm(emb[first] - emb[second], axis=1).mean())


# --- reporting --------------------------------------------------------------------------
def mean_confidence_interval(values: Sequence[float], confidence: float = 0.95
                             ) -> tuple[float, float]:
    """Mean and half-width of the Student-t confidence interval of the mean, for metrics
    repeated over seeds: (n,) → (mean, h), the interval is mean ± h. With one value the
    half-width is nan (no spread to estimate)."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if len(values) == 0:
        raise ValueError("no values")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    mean = float(values.mean())
    if len(values) < 2:
        return mean, float("nan")
    sem = values.std(ddof=1) / np.sqrt(len(values))
    return mean, float(sem * stats.t.ppf((1 + confidence) / 2, len(values) - 1))


def mpjpe_mm(reference: np.ndarray, estimate: np.ndarray, root_aligned: bool) -> np.ndarray:
    """Per-joint position errors in mm, (T, 22, 3) pair → (T, 22); root-aligned subtracts
    each frame's pelvis from both first."""
    if root_aligned:
        reference = reference - reference[:, :1]
        estimate = estimate - estimate[:, :1]
    return np.linalg.norm(reference - estimate, axis=-1) * 1000.0
