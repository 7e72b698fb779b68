"""Evidence behind the action detectors' thresholds (smoogpt.motion.actions.ActionThresholds):
for each detector, the quantiles of its measurement on real clips that do the action and on
Bandai takes that do not, and how often the detector fires on each set.

    PYTHONPATH=. .venv/bin/python scripts/calibrate_actions.py      # a few minutes (Bandai BVH parsing)

"Do" clips: CMU m21 (jump 0–7.5 s and 7.5–12.2 s, jumping-jack 0–4 s and 8–13 s), HDM05 (all 31)
and DeepMimic (crawl, cartwheel, backflip, sideflip, roll, jump), read from ../shared/data.
"Don't": every Bandai-1 take and 130 Bandai-2 takes drawn with seed 0 (walks, runs, dashes,
waves, raises, bows, punches, kicks, slashes, a dance). Joints are cached under
.cache/actions/ (git-ignored); nothing is written into the repository.
"""

from __future__ import annotations

import random
import tarfile
from pathlib import Path

import numpy as np

from smoogpt import skeleton as sk
from smoogpt.motion.kinematics import measure

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data"
CACHE = REPO / ".cache" / "actions"
J = sk.JOINT_INDEX


def _unpack(archive: Path) -> Path:
    target = CACHE / "sources" / archive.stem.split(".")[0]
    if not target.exists():
        target.mkdir(parents=True)
        with tarfile.open(archive) as tar:
            tar.extractall(target, filter="data")
    return target


def _cached(name: str, load) -> np.ndarray:
    path = CACHE / f"{name}.npy"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        np.save(path, load().astype(np.float32))
    return np.load(path).astype(np.float64)


def do_clips() -> dict[str, list[np.ndarray]]:
    from smoogpt.motion.asf_amc import local_motion_from_asf_amc, parse_amc, parse_asf
    from smoogpt.motion.deepmimic import local_motion_from_deepmimic, parse_deepmimic
    from smoogpt.motion.retarget import load_motion_joints, retarget_local

    m21 = _unpack(SHARED / "cmu-m21-content" / "cmu-m21-content.tar.xz") / "cmu-m21-content" / "content"
    jump = _cached("m21_jump", lambda: load_motion_joints(m21 / "jump.bvh"))
    jacks = _cached("m21_jumping-jack", lambda: load_motion_joints(m21 / "jumping-jack.bvh"))
    out = {"jump": [jump[:150]], "hop": [jump[150:244]], "jacks": [jacks[:80]], "squat": [jacks[160:260]]}
    hdm = _unpack(SHARED / "hdm05" / "hdm05.tar.xz") / "hdm05-everyday"
    by_folder = {"squat_and_stand_up": "squat", "lie_down_on_floor": "lie_down", "bend_down_to_floor": "bend_down",
                 "arm_circles_overhead": "arm_circles", "throw_two_handed": "two_hand_throw",
                 "reach_up_high": "reach_up", "jump_forward_both_feet": "jump"}
    for amc in sorted(hdm.glob("amc/*/*.amc")):
        if amc.parent.name not in by_folder:
            continue

        def load(amc=amc):
            skeleton = parse_asf((hdm / "asf" / f"HDM_{amc.name.split('_')[1]}.asf").read_text(encoding="latin-1"))
            local = local_motion_from_asf_amc(skeleton, parse_amc(amc.read_text(encoding="latin-1"), skeleton), 120)
            return retarget_local(local, fix_axes=False)[0]     # Y up per the README; lying clips stay lying
        out.setdefault(by_folder[amc.parent.name], []).append(_cached(f"hdm05_{amc.stem}", load))
    dm = _unpack(SHARED / "deepmimic" / "deepmimic.tar.xz") / "deepmimic" / "motions"
    for name, action in (("crawl", "crawl"), ("cartwheel", "inverted"), ("backflip", "inverted"),
                         ("sideflip", "inverted"), ("roll", "inverted"), ("jump", "jump")):
        def load(name=name):
            rows = parse_deepmimic((dm / f"humanoid3d_{name}.txt").read_text())
            return retarget_local(local_motion_from_deepmimic(rows), fix_axes=False, scheme="deepmimic")[0]
        out.setdefault(action, []).append(_cached(f"dm_{name}", load))
    return out


def dont_clips() -> list[np.ndarray]:
    from smoogpt.motion.retarget import load_motion_joints

    clips = []
    for dataset, keep in ((1, None), (2, 130)):
        with tarfile.open(SHARED / "bandai-namco" / f"dataset-{dataset}.tar.xz") as tar:
            members = [m for m in tar.getmembers() if m.name.endswith(".bvh")]
            if keep:
                random.Random(0).shuffle(members)
                members = members[:keep]
            for m in members:
                name = m.name.rsplit("/", 1)[-1][:-4]
                path = CACHE / "bandai" / f"{name}.npy"
                if not path.exists():
                    m.name = m.name.rsplit("/", 1)[-1]
                    tar.extract(m, CACHE / "bandai-bvh", filter="data")
                    path.parent.mkdir(parents=True, exist_ok=True)
                    np.save(path, load_motion_joints(CACHE / "bandai-bvh" / m.name).astype(np.float32))
                clips.append(np.load(path).astype(np.float64))
    return clips


def signals(joints: np.ndarray) -> dict[str, float]:
    """The detectors' raw measurements of one clip, on the describer's scaled, floored body."""
    stats = measure(joints)
    leg = np.median(sum(np.linalg.norm(joints[:, J[f"{s}_knee"]] - joints[:, J[f"{s}_hip"]], axis=-1)
                        + np.linalg.norm(joints[:, J[f"{s}_ankle"]] - joints[:, J[f"{s}_knee"]], axis=-1)
                        for s in ("left", "right")) / 2)
    ref = sk.BONE_LENGTHS[J["left_knee"]] + sk.BONE_LENGTHS[J["left_ankle"]]
    j = joints * (ref / leg)
    feet = j[:, [J["left_ankle"], J["right_ankle"], J["left_foot"], J["right_foot"]], 1]
    j[..., 1] -= np.percentile(feet.min(axis=1), 2)
    ratio = j[:, 0, 1] / stats.standing_pelvis_height
    trunk = j[:, J["neck"]] - j[:, 0]
    trunk_deg = np.degrees(np.arccos(np.clip(trunk[:, 1] / np.linalg.norm(trunk, axis=-1), -1, 1)))
    wrist_low = np.minimum(j[:, J["left_wrist"], 1], j[:, J["right_wrist"], 1])
    a = stats.actions
    return {"pelvis_min": float(ratio.min()), "pelvis_max": float(ratio.max()), "trunk_max_deg": float(trunk_deg.max()),
            "wrist_min": float(wrist_low.min()), "jumps": a.jumps, "jacks": a.jacks, "squats": a.squats,
            "hops": a.left_leg.hops + a.right_leg.hops, "lying": bool(a.lying), "crawl": a.crawl_share >= 0.5,
            "inverted": a.inverted_share > 0, "bend_down": a.bend_to_floor, "claps": a.claps,
            "arm_circles": a.left_arm.circles + a.right_arm.circles, "two_hand_throw": a.two_hand_throws,
            "reach_up": a.left_arm.reaches_up or a.right_arm.reaches_up}


FIRES = {"jump": "jumps", "hop": "hops", "jacks": "jacks", "squat": "squats", "lie_down": "lying", "crawl": "crawl",
         "inverted": "inverted", "bend_down": "bend_down", "arm_circles": "arm_circles",
         "two_hand_throw": "two_hand_throw", "reach_up": "reach_up"}
MEASURES = ("pelvis_min", "pelvis_max", "trunk_max_deg", "wrist_min")


def _q(values) -> str:
    return " / ".join(f"{v:.2f}" for v in np.quantile(values, (0.0, 0.05, 0.5, 0.95, 1.0)))


def main() -> None:
    dont = [signals(c) for c in dont_clips()]
    print(f"don't: {len(dont)} Bandai takes; measure quantiles (min / 5% / median / 95% / max):")
    for m in MEASURES:
        print(f"  {m:14s} {_q([d[m] for d in dont])}")
    print("detector                 do: fires / clips   don't: fires / takes   do-clip measures (min / 5% / 50% / 95% / max)")
    for action, clips in do_clips().items():
        do = [signals(c) for c in clips]
        key = FIRES[action]
        fired = sum(1 for d in do if d[key])
        false = sum(1 for d in dont if d[key])
        print(f"  {action:22s} {fired:3d} / {len(do):<3d}            {false:3d} / {len(dont):<3d}")
        for m in MEASURES:
            print(f"      {m:14s} {_q([d[m] for d in do])}")


if __name__ == "__main__":
    main()
