"""CMU motions as exponential maps (the 38-joint CMU skeleton of Li et al., CVPR 2018) read into our 22 joints.

    joints, report = read_expmap(csv_text, fps=120)       # (T, 22, 3) metres, Y up, 20 fps

The format: CSV, no header, 117 floats a row: the root translation X Y Z (CMU ASF units,
× 0.0254/0.45 = metres), then for each joint j = 0..37 its exponential map r_j (a rotation
vector, radians; joint 0's is the root's global orientation). Row 0 of the files is a
constant reference pose, not motion (`skip_rows`, default 1).

Forward kinematics as the source repository states it, with row vectors:
p_j = p_parent + o_j · G_parent, G_j = R_j · G_parent, R_j = Rodrigues(r_j). In column
vectors the joint's local rotation is M_j = R_jᵀ (a rotation by −θ about r_j/θ), the world
rotation W_j = W_parent · M_j and p_j = p_parent + W_parent · o_j — exactly the
`retarget.LocalMotion` convention. The joints are named after the CMU ASF bone that starts
at each (the "acclaim" scheme; end sites "<bone>_end"). Y is up; the rest pose faces +Z
with its left at +X.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from smoogpt import skeleton as sk
from smoogpt.errors import MotionFileError
from smoogpt.motion.asf_amc import INCH
from smoogpt.motion.retarget import LocalMotion, RetargetReport, retarget_local

# CMU length units (ASF `length 0.45`): one unit is 1/0.45 inch.
METRES_PER_UNIT = INCH / 0.45
MAX_ROWS = 200_000

# (name, parent, offset from the parent in ASF units) for the 38 joints, as in the data's README.
JOINTS: tuple[tuple[str, int, tuple[float, float, float]], ...] = (
    ("root", -1, (0.0, 0.0, 0.0)),
    ("lhipjoint", 0, (0.0, 0.0, 0.0)),
    ("lfemur", 1, (1.65674, -1.80282, 0.62477)),
    ("ltibia", 2, (2.5972, -7.13576, 0.0)),
    ("lfoot", 3, (2.49236, -6.8477, 0.0)),
    ("ltoes", 4, (0.19704, -0.54136, 2.14581)),
    ("ltoes_end", 5, (0.0, 0.0, 1.11249)),
    ("rhipjoint", 0, (0.0, 0.0, 0.0)),
    ("rfemur", 7, (-1.6107, -1.80282, 0.62476)),
    ("rtibia", 8, (-2.59502, -7.12977, 0.0)),
    ("rfoot", 9, (-2.4678, -6.78024, 0.0)),
    ("rtoes", 10, (-0.23024, -0.63258, 2.13368)),
    ("rtoes_end", 11, (0.0, 0.0, 1.11569)),
    ("lowerback", 0, (0.0, 0.0, 0.0)),
    ("upperback", 13, (0.01961, 2.0545, -0.14112)),
    ("thorax", 14, (0.01021, 2.06436, -0.05921)),
    ("lowerneck", 15, (0.0, 0.0, 0.0)),
    ("upperneck", 16, (0.00713, 1.56711, 0.14968)),
    ("head", 17, (0.03429, 1.56041, -0.10006)),
    ("head_end", 18, (0.01305, 1.6256, -0.05265)),
    ("lclavicle", 15, (0.0, 0.0, 0.0)),
    ("lhumerus", 20, (3.54205, 0.90436, -0.17364)),
    ("lradius", 21, (4.86513, 0.0, 0.0)),
    ("lwrist", 22, (3.35554, 0.0, 0.0)),
    ("lhand", 23, (0.0, 0.0, 0.0)),
    ("lfingers", 24, (0.66117, 0.0, 0.0)),
    ("lfingers_end", 25, (0.53306, 0.0, 0.0)),
    ("lthumb", 23, (0.0, 0.0, 0.0)),
    ("lthumb_end", 27, (0.5412, 0.0, 0.5412)),
    ("rclavicle", 15, (0.0, 0.0, 0.0)),
    ("rhumerus", 29, (-3.49802, 0.75994, -0.32616)),
    ("rradius", 30, (-5.02649, 0.0, 0.0)),
    ("rwrist", 31, (-3.36431, 0.0, 0.0)),
    ("rhand", 32, (0.0, 0.0, 0.0)),
    ("rfingers", 33, (-0.73041, 0.0, 0.0)),
    ("rfingers_end", 34, (-0.58887, 0.0, 0.0)),
    ("rthumb", 32, (0.0, 0.0, 0.0)),
    ("rthumb_end", 36, (-0.59786, 0.0, 0.59786)),
)
NUM_EXPMAP_JOINTS = len(JOINTS)
ROW_WIDTH = 3 + 3 * NUM_EXPMAP_JOINTS
assert ROW_WIDTH == 117


class ExpMapError(MotionFileError):
    """An exponential-map CSV that cannot be read."""


def parse_expmap(text: str, source: str = "exp-map CSV", max_rows: int = MAX_ROWS) -> np.ndarray:
    """The (F, 117) rows of an exp-map CSV; ExpMapError for a row of another width, a
    value that is no number, NaN or inf."""
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line:
            continue
        values = line.split(",")
        if len(values) != ROW_WIDTH:
            raise ExpMapError(f"{source} line {number}: {len(values)} values; a row has {ROW_WIDTH} (root "
                              f"translation 3 + {NUM_EXPMAP_JOINTS} exponential maps × 3)")
        try:
            rows.append([float(v) for v in values])
        except ValueError:
            raise ExpMapError(f"{source} line {number}: a value is not a number") from None
        if len(rows) > max_rows:
            raise ExpMapError(f"{source}: more than {max_rows} rows")
    if not rows:
        raise ExpMapError(f"{source}: no rows")
    out = np.asarray(rows)
    if not np.all(np.isfinite(out)):
        raise ExpMapError(f"{source} line {int(np.argwhere(~np.isfinite(out))[0, 0]) + 1}: NaN or inf")
    return out


def local_motion_from_expmap(rows: np.ndarray, fps: float, skip_rows: int = 1) -> LocalMotion:
    """Rows (F, 117) as a LocalMotion in metres (see the module docstring)."""
    rows = rows[skip_rows:]
    if len(rows) < 2:
        raise ExpMapError(f"{len(rows)} motion rows after skipping {skip_rows}: too few for a motion")
    frames = len(rows)
    offsets = np.array([offset for *_, offset in JOINTS])
    translations = np.broadcast_to(offsets, (frames, NUM_EXPMAP_JOINTS, 3)).copy()
    translations[:, 0] = rows[:, 0:3]
    vectors = rows[:, 3:].reshape(frames * NUM_EXPMAP_JOINTS, 3)
    # M_j = Rodrigues(r_j)ᵀ = the rotation by −r_j (column vectors)
    rotations = Rotation.from_rotvec(-vectors).as_matrix().reshape(frames, NUM_EXPMAP_JOINTS, 3, 3)
    return LocalMotion(tuple(name for name, *_ in JOINTS), tuple(parent for _, parent, _ in JOINTS),
                       translations * METRES_PER_UNIT, rotations, np.arange(frames) / float(fps))


def read_expmap(text: str, fps: float = 120.0, target_fps: float = sk.FPS, skip_rows: int = 1,
                source: str = "exp-map CSV") -> tuple[np.ndarray, RetargetReport]:
    """(T, 22, 3) SMPL joints (metres, Y up) at `target_fps` and a RetargetReport from an
    exp-map CSV text recorded at `fps` (the CMU files: 120), its first `skip_rows` rows dropped."""
    return retarget_local(local_motion_from_expmap(parse_expmap(text, source), fps, skip_rows), target_fps,
                          scheme="acclaim", up_known=True)
