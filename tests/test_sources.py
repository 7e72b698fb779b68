"""One reader per open motion source, one skeleton: each source's real file comes out with the
performer's left on the left, feet on the floor, SMPL-like limbs, the right duration at 20 fps,
and a 263-d round trip; bad uploads of the new formats are refused with a specific error."""

from __future__ import annotations

import io
import json
import tarfile
import zipfile
from pathlib import Path

import numpy as np
import pytest

from smoogpt import skeleton as sk
from smoogpt.data import cmu_acrnn, cmu_expmap, cmu_iclone, cmu_m21, deepmimic, hdm05
from smoogpt.data.clips import ClipSpec
from smoogpt.data.open_sources import assign_open_splits
from smoogpt.errors import MotionFileError
from smoogpt.motion.io import load_motion_file
from smoogpt.motion.representation import canonicalize, features_from_joints, joints_from_features
from tests.conftest import SHARED_DATA
from tests.test_representation import _align_yaw

IJ = sk.JOINT_INDEX
FEET = (IJ["left_ankle"], IJ["right_ankle"], IJ["left_foot"], IJ["right_foot"])
# Long limb bones (joint → its parent) and how far from SMPL's they may be after the readers'
# scaling (which sets the mean thigh + shin to SMPL's): legs ±15 %, upper arms ±20 % (the
# Character Creator rig's measure 0.82 of SMPL's). The CMU skeletons' forearms (elbow → wrist)
# are 0.6–0.7 of SMPL's and their torsos shorter; the 263-d features put every clip on
# HumanML3D's skeleton anyway, so those are not held to SMPL's.
LIMB_TOLERANCE = {"left_knee": 0.15, "right_knee": 0.15, "left_ankle": 0.15, "right_ankle": 0.15,
                  "left_elbow": 0.2, "right_elbow": 0.2}


def _unpack(tmp_path: Path, folder: str, members: list[str]) -> Path:
    """Extract only `members` (paths below the tarball's top folder) into tmp_path; skip without shared data."""
    archive = SHARED_DATA / folder / f"{folder}.tar.xz"
    if not archive.exists():
        pytest.skip(f"shared data {archive} not available")
    with tarfile.open(archive) as tar:
        top = tar.next().name.split("/")[0]
        wanted = {f"{top}/{m}" for m in members}
        chosen = [info for info in tar.getmembers() if info.name in wanted]
        assert len(chosen) == len(members), f"missing in {archive}: {members}"
        tar.extractall(tmp_path, members=chosen, filter="data")
    return tmp_path / top


def _spec(module, root: Path, clip_id: str) -> ClipSpec:
    return next(spec for spec in module.list_clips(root) if spec.clip_id == clip_id)


def _read(module, root: Path, clip_id: str):
    spec = _spec(module, root, clip_id)
    joints, report = module.read_clip(spec, root)
    return spec, joints, report


def _check_common(joints: np.ndarray, report, source_frames_after_skip: int, true_fps: float) -> np.ndarray:
    """The shared checks; returns the canonical joints recovered from the features."""
    assert joints.dtype.kind == "f" and joints.shape[1:] == (sk.NUM_JOINTS, 3) and np.all(np.isfinite(joints))
    # duration kept within one frame at 20 fps
    source_seconds = (source_frames_after_skip - 1) / true_fps
    assert abs((len(joints) - 1) / sk.FPS - source_seconds) <= 1.0 / sk.FPS
    # left is left: left hip − right hip points along up × forward (forward from the feet's horizontal direction)
    across = joints[:, IJ["left_hip"]] - joints[:, IJ["right_hip"]]
    feet = (joints[:, IJ["left_foot"]] - joints[:, IJ["left_ankle"]]
            + joints[:, IJ["right_foot"]] - joints[:, IJ["right_ankle"]])
    forward = feet * np.array([1.0, 0.0, 1.0])
    leftward = np.cross(np.array([0.0, 1.0, 0.0]), forward)
    cosine = np.einsum("ti,ti->t", across, leftward) / (
        np.linalg.norm(across, axis=-1) * np.linalg.norm(leftward, axis=-1) + 1e-9)
    assert np.median(cosine) > 0.7, f"left hip not on the performer's left (median cosine {np.median(cosine):.2f})"
    assert not report.mirrored and not report.turned_up
    # limb bones within ±15 % of SMPL's after the reader's scaling
    for name, tolerance in LIMB_TOLERANCE.items():
        j = IJ[name]
        length = np.median(np.linalg.norm(joints[:, j] - joints[:, sk.PARENTS[j]], axis=-1))
        assert abs(length / sk.BONE_LENGTHS[j] - 1) < tolerance, f"{name} bone {length:.3f} m vs {sk.BONE_LENGTHS[j]:.3f}"
    # 263-d round trip: the joints recovered from the features are the canonical joints within 1 mm
    features = features_from_joints(joints)
    assert features.shape == (len(joints) - 1, sk.FEATURE_DIM)
    recovered = joints_from_features(features)
    canonical = canonicalize(joints)[:-1]
    assert np.abs(_align_yaw(recovered, canonical) - canonical).max() < 1e-3
    return recovered


def _standing_floor(canonical: np.ndarray) -> float:
    """The lowest foot joint's height in the clip's standing frames (10th percentile over
    frames), after the features' floor handling (the clip's lowest point at 0)."""
    return float(np.percentile(canonical[:, FEET, 1].min(axis=1), 10))


def _travel_agrees_with_facing(joints: np.ndarray) -> float:
    travel = (joints[-1, 0] - joints[0, 0]) * np.array([1.0, 0.0, 1.0])
    feet = (joints[:, IJ["left_foot"]] - joints[:, IJ["left_ankle"]]).mean(0) * np.array([1.0, 0.0, 1.0])
    return float(travel @ feet / (np.linalg.norm(travel) * np.linalg.norm(feet)))


def test_cmu_iclone_walk_with_a_t_pose_frame(tmp_path):
    root = _unpack(tmp_path, "cmu-iclone", ["bvh/007_03.bvh", "cmu_index.csv"])
    spec, joints, report = _read(cmu_iclone, root, "007_03")
    assert spec.label == "walk" and spec.skip_frames == 1 and report.scheme == "character_creator"
    canonical = _check_common(joints, report, 208 - 1, 60.0)
    assert abs(_standing_floor(canonical)) < 0.03
    assert _travel_agrees_with_facing(joints) > 0.8
    # the T-pose at the origin is gone: the first frame is already near the second
    assert np.linalg.norm(joints[1, 0] - joints[0, 0]) < 0.1


def test_cmu_acrnn_salsa_is_read_at_60_fps(tmp_path):
    root = _unpack(tmp_path, "cmu-acrnn", ["salsa/01.bvh"])
    spec, joints, report = _read(cmu_acrnn, root, "salsa-01")
    assert spec.fps == 60.0 and report.scheme == "poser"
    canonical = _check_common(joints, report, 2243 - 10, 60.0)
    assert 36.5 < len(joints) / sk.FPS < 37.5          # at the header's 120 fps it would be 18.6 s
    # not held to ±3 cm: the dancer is on the balls of the feet and a few frames dip a foot
    # 6 cm below the rest (the floor is the clip's lowest point): 6.1 cm measured
    assert 0.0 <= _standing_floor(canonical) < 0.08


def test_cmu_m21_walk(tmp_path):
    root = _unpack(tmp_path, "cmu-m21-content", ["content/walk.bvh"])
    spec, joints, report = _read(cmu_m21, root, "walk")
    assert report.scheme == "cmu"
    canonical = _check_common(joints, report, 162, 60.0)
    assert abs(_standing_floor(canonical)) < 0.03
    assert _travel_agrees_with_facing(joints) > 0.8


def test_cmu_expmap_basketball_skips_the_reference_row(tmp_path):
    root = _unpack(tmp_path, "cmu-expmap", ["train/basketball/basketball_1.txt"])
    spec, joints, report = _read(cmu_expmap, root, "train-basketball_1")
    assert spec.skip_frames == 1 and report.scheme == "acclaim"
    canonical = _check_common(joints, report, 721, 120.0)
    assert abs(_standing_floor(canonical)) < 0.03
    assert _travel_agrees_with_facing(joints) > 0.8          # "basketball, moving forward", 4.8 m
    assert 4.0 < np.linalg.norm((joints[-1, 0] - joints[0, 0])[[0, 2]]) < 5.5


def test_deepmimic_walk_and_cartwheel(tmp_path):
    root = _unpack(tmp_path, "deepmimic", ["motions/humanoid3d_walk.txt", "motions/humanoid3d_cartwheel.txt"])
    spec, joints, report = _read(deepmimic, root, "walk")
    assert spec.fps == 30.0 and report.scheme == "deepmimic"
    canonical = _check_common(joints, report, 39, 30.0)
    assert abs(_standing_floor(canonical)) < 0.03
    # x forward in the file → +Z here; it walks about 1.2 m
    assert (joints[-1, 0] - joints[0, 0])[2] > 1.0
    _, cartwheel, _ = _read(deepmimic, root, "cartwheel")
    head_above_pelvis = cartwheel[:, IJ["head"], 1] - cartwheel[:, IJ["pelvis"], 1]
    assert head_above_pelvis[0] > 0.4 and head_above_pelvis.min() < -0.2    # goes through an inverted pose


def test_hdm05_reach_up_high_raises_the_right_hand(tmp_path):
    amc = "amc/reach_up_high/HDM_bd_grabHighR_001_120.amc"
    root = _unpack(tmp_path, "hdm05", ["asf/HDM_bd.asf", amc])
    spec, joints, report = _read(hdm05, root, "HDM_bd_grabHighR_001")
    assert spec.licence == "CC BY-SA 3.0" and report.scheme == "acclaim" and report.units == "metres"
    canonical = _check_common(joints, report, 253, 120.0)
    assert abs(_standing_floor(canonical)) < 0.03
    right, left = joints[:, IJ["right_wrist"], 1].max(), joints[:, IJ["left_wrist"], 1].max()
    assert right > joints[:, IJ["head"], 1].max() and right > left + 0.4


# --- splits -------------------------------------------------------------------------------
def test_open_splits_are_frozen_and_cover_every_repeated_label():
    def spec(clip, label, group=""):
        return ClipSpec("demo", clip, f"{clip}.bvh", "MIT", 60.0, label, "", group=group)

    specs = [spec(f"walk-{i}", "walk") for i in range(10)] + [spec("jump-1", "jump"), spec("jump-2", "jump"),
                                                              spec("solo", "cartwheel"),
                                                              spec("pair-a", "salsa", "take-1"),
                                                              spec("pair-b", "salsa", "take-1"),
                                                              spec("other", "salsa")]
    split = assign_open_splits(specs)
    assert split == assign_open_splits(list(reversed(specs)))
    assert sum(split[f"walk-{i}"] == "test" for i in range(10)) == 2
    assert sorted(split[c] for c in ("jump-1", "jump-2")) == ["test", "train"]
    assert split["solo"] == "train"
    assert split["pair-a"] == split["pair-b"] != split["other"]


# --- uploads through smoogpt.motion.io ---------------------------------------------------
@pytest.fixture
def hdm05_texts(tmp_path):
    amc = "amc/reach_up_high/HDM_bd_grabHighR_001_120.amc"
    root = _unpack(tmp_path / "src", "hdm05", ["asf/HDM_bd.asf", amc])
    return (root / "asf/HDM_bd.asf").read_bytes(), (root / amc).read_bytes()


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in members.items():
            archive.writestr(name, content)
    return path


def _refused(path: Path, message: str) -> None:
    before = sorted(p.name for p in path.parent.iterdir()), path.read_bytes()
    with pytest.raises(MotionFileError, match=message):
        load_motion_file(path)
    assert (sorted(p.name for p in path.parent.iterdir()), path.read_bytes()) == before


def test_asf_amc_uploads_as_zip_or_tar(tmp_path, hdm05_texts):
    asf, amc = hdm05_texts
    loaded = load_motion_file(_zip(tmp_path / "take.zip", {"take/HDM_bd.asf": asf, "take/grab.amc": amc}))
    assert loaded.kind == "asf_amc" and loaded.info["rig"] == "acclaim"
    assert abs(loaded.seconds - 2.1) < 0.1
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        for name, content in (("a.asf", asf), ("a.amc", amc)):
            info = tarfile.TarInfo(name)
            info.size = len(content)
            tar.addfile(info, io.BytesIO(content))
    (tmp_path / "take.tgz").write_bytes(buffer.getvalue())
    assert np.allclose(load_motion_file(tmp_path / "take.tgz").features, loaded.features)


def test_bad_asf_amc_uploads_are_refused(tmp_path, hdm05_texts):
    asf, amc = hdm05_texts
    lines = amc.split(b"\n")
    truncated = b"\n".join(lines[:len(lines) // 2 - 7])        # stops inside a frame
    _refused(_zip(tmp_path / "truncated.zip", {"s.asf": asf, "m.amc": truncated}), "lacks the bones")
    no_bonedata = asf.replace(b":bonedata", b":bones")
    _refused(_zip(tmp_path / "nobones.zip", {"s.asf": no_bonedata, "m.amc": amc}), "no ':bonedata' section")
    nan = amc.replace(b"ltibia 45.2905", b"ltibia nan", 1)
    _refused(_zip(tmp_path / "nan.zip", {"s.asf": asf, "m.amc": nan}), "NaN or inf")
    _refused(_zip(tmp_path / "two.zip", {"s.asf": asf, "a.amc": amc, "b.amc": amc}), "exactly one .amc")
    _refused(_zip(tmp_path / "noasf.zip", {"m.amc": amc}), "exactly one .asf")


def test_deepmimic_upload_and_bad_json(tmp_path):
    root = _unpack(tmp_path / "src", "deepmimic", ["motions/humanoid3d_jump.txt"])
    text = (root / "motions/humanoid3d_jump.txt").read_text()
    good = tmp_path / "jump.txt"
    good.write_text(text)
    loaded = load_motion_file(good)
    assert loaded.kind == "deepmimic" and abs(loaded.seconds - 1.767) < 0.1
    document = json.loads(text)
    bad = tmp_path / "bad.json"
    bad.write_text(text[: len(text) // 2])
    _refused(bad, "malformed JSON")
    document["Frames"][5] = document["Frames"][5][:-1]
    bad.write_text(json.dumps(document))
    _refused(bad, "frame 5 has 43 values")
    document["Frames"][5] = json.loads(text)["Frames"][5]
    document["Frames"][7][9] = float("nan")
    bad.write_text(json.dumps(document))                       # json writes NaN, Python reads it back
    _refused(bad, "frame 7, column 9 is NaN or inf")
    bad.write_text(json.dumps({"Loop": "wrap"}))
    _refused(bad, "\"Frames\" list")


def test_the_describer_reads_a_real_climb_and_the_climb_segment_is_cut_from_it(tmp_path):
    """CMU 01_08 ("playground - climb, sit, dangle legs ..."): its 1.5–7.5 s segment climbs onto
    the frame (pelvis and feet end higher up), and the describer says so."""
    from smoogpt.data.open_contents import SEGMENTS
    from smoogpt.motion.kinematics import measure
    from smoogpt.text.describer import describe

    root = _unpack(tmp_path, "cmu-iclone", ["bvh/001_08.bvh", "cmu_index.csv"])
    _, joints, _ = _read(cmu_iclone, root, "001_08")
    (content, first, end), = SEGMENTS["cmu-iclone/001_08"]
    canonical = joints_from_features(features_from_joints(joints))
    segment = canonical[int(first * sk.FPS):int(end * sk.FPS)]
    assert content == "climb" and measure(segment).actions.climbs
    assert describe(segment)["parts"]["root"].startswith("climbs up onto")
    assert not measure(canonical[:int(first * sk.FPS)]).actions.climbs     # standing before it climbs
