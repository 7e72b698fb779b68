"""Style that survives (issue 35): the constraints never pull a real style toward normal.
A claim's target band is its clause's band intersected with what the style's own real train
takes show (assets/lexicon/style_bands.json, measured on the built Bandai data), so a real
active walk keeps its bounce, and the style's signature — the statistics separating its real
takes from normal ones — is reported before and after the constraints and kept."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smoogpt.motion.kinematics import measure
from smoogpt.refine.constraints import enforce_claims, style_signature
from smoogpt.refine.style_bands import STYLE_BANDS_FILE, load_style_bands, measure_style_bands

ACTIVE_WALK_BOUNCE = 0.07        # m: the real active walk


@pytest.fixture(scope="module")
def train_walks(tmp_path_factory):
    """The built dataset's train walks of three styles, or (a clean clone: no cache) a few real
    Bandai-2 walks of them converted from the shared archive."""
    from smoogpt import data
    from tests.conftest import convert_bandai_takes

    if (data.default_cache_dir() / "manifest.json").exists():
        return data.load_takes("train", contents=("walk",), styles=("active", "normal", "feminine"))
    names = {f"walk_{style}_{i:03d}": "train" for style in ("active", "normal", "feminine") for i in (1, 2, 3)}
    return convert_bandai_takes(2, names, tmp_path_factory.mktemp("bandai2_walks"))


@pytest.fixture(scope="module")
def model():
    from smoogpt.pipeline import SMooGPT

    return SMooGPT.from_pretrained()


def _middle(takes, style: str) -> np.ndarray:
    """The middle 4 s of the first Bandai-2 walk of `style` (past the first steps)."""
    take = next(t for t in takes if t.style == style and t.dataset == 2 and len(t.joints) >= 100)
    start = (len(take.joints) - 80) // 2
    return take.joints[start:start + 80]


def test_the_bands_are_bandai_statistics_with_their_licence():
    data = json.loads(STYLE_BANDS_FILE.read_text())
    assert "CC BY-NC" in data["licence"] and "Bandai" in data["licence"]
    bands = load_style_bands()
    low, high = bands.band("active", "walk", "bounce")
    assert 0.05 < low < high and high > ACTIVE_WALK_BOUNCE        # real active walks bounce
    assert bands.band("elderly", "walk", "bounce") is None       # held out: no data, no band
    signature = {s.statistic: s.direction for s in bands.signature("active", "walk")}
    assert signature.get("bounce") == 1 and signature.get("elbow_deg") == -1   # bouncier, elbows bent


def test_the_shipped_bands_are_what_the_train_takes_show(train_walks):
    measured = measure_style_bands([t for t in train_walks if t.style == "active"])
    shipped = load_style_bands()
    # the shipped file pools every content's walk-family windows: active walks lie inside its band
    low, high = shipped.band("active", "walk", "bounce")
    median = measured.median("active", "walk", "bounce")
    assert low <= median <= high


def test_walk_active_keeps_its_bounce(model):
    result = model.stylize(content="a person walks forward", style="active", seconds=4.0, seed=0)
    report = result.generation.constraints
    bounce = measure(result.generation.joints).root.bounce
    low, high = load_style_bands().band("active", "walk", "bounce")
    assert low <= bounce <= high and bounce > 0.06
    assert report["style"]["name"] == "active"
    # Without the style's band, "no bounce" (a normal walk's words, which the walk's content
    # texts bring) flattens the same motion: what the issue measured (0.07 m → 0.03 m).
    parts = {**{p: t for p, t in result.composed.items() if t}, "root": "moves forward at a moderate pace, no bounce"}
    raw = model.stylize(content="a person walks forward", style="active", seconds=4.0, seed=0,
                        constraints=False).generation.joints
    flattened, _ = enforce_claims(raw, parts)
    kept, _ = enforce_claims(raw, parts, style="active")
    assert measure(raw).root.bounce > 0.06
    assert measure(flattened).root.bounce < 0.045 < 0.06 < measure(kept).root.bounce


def test_enforcing_a_clause_keeps_the_signature(train_walks):
    from smoogpt.text.describer import describe

    joints = _middle(train_walks, "active")
    # The words of a normal walk on a real active walk: "no bounce", a straight elbow, upright.
    parts = {**describe(joints)["parts"], "root": "moves forward at a moderate pace, no bounce",
             "backbone": "upright", "left_arm": "elbow straight", "right_arm": "elbow straight"}
    before = style_signature("active", joints)
    assert before and np.mean(list(before.values())) > 0.5           # a real active walk shows it
    unbound, _ = enforce_claims(joints, parts)
    bound, report = enforce_claims(joints, parts, style="active")
    assert report.style["signature_before"] == before
    after, erased = report.style["signature_after"], style_signature("active", unbound)
    assert np.mean(list(erased.values())) < np.mean(list(before.values())) - 0.2   # the words alone erase it
    for statistic, value in before.items():            # bound by the style, every statistic is kept
        assert after[statistic] >= min(value, 1.0) - 0.15, (statistic, value, after[statistic])


def test_a_clause_the_style_allows_is_still_enforced(train_walks):
    from smoogpt.text.calibration import load_calibration
    from smoogpt.text.describer import describe

    joints = _middle(train_walks, "feminine")
    low, high = load_style_bands().band("feminine", "walk", "head_pitch_deg")
    head_up_edge = load_calibration().edges["walk"]["head_pitch_deg"][0]
    pitch = measure(joints).backbone.head_pitch_deg
    assert pitch > head_up_edge and low < head_up_edge      # real feminine walks may hold the head up
    out, report = enforce_claims(joints, {**describe(joints)["parts"], "backbone": "head up"}, style="feminine")
    row = next(r for r in report.claims if r["quantity"] == "grade:head_pitch_deg")
    # the target: the clause's band ("head up": below the first edge) within the style's
    assert row["target_band"] == pytest.approx([low, head_up_edge], abs=1e-3)
    after = measure(out).backbone.head_pitch_deg
    assert row["enforced"] and low - 1e-3 <= after < head_up_edge


def test_style_strength_zero_is_the_content_only_motion(model):
    content = "a person walks forward"
    zero = model.stylize(content=content, style="active", seconds=4.0, seed=0, style_strength=0.0)
    other = model.stylize(content=content, style="old", seconds=4.0, seed=0, style_strength=0.0)
    reasoned = model.reason_content(content, seed=0)
    alone = model.generate(dict(zero.content.parts), seconds=4.0, seed=0, content_hint=reasoned.grounded_to)
    assert zero.composed == zero.content.parts
    assert np.array_equal(zero.generation.joints, alone.joints)
    assert np.array_equal(zero.generation.joints, other.generation.joints)     # no style is left in it
    full = model.stylize(content=content, style="active", seconds=4.0, seed=0)
    assert not np.array_equal(zero.generation.joints, full.generation.joints)


def test_the_style_signature_grows_with_the_strength(model):
    from smoogpt.errors import InputError

    means = []
    for strength in (0.0, 0.5, 1.0, 1.5):
        result = model.stylize(content="a person walks forward", style="active", seconds=4.0, seed=0,
                               style_strength=strength)
        means.append(float(np.mean(list(style_signature("active", result.generation.joints).values()))))
    assert all(a < b for a, b in zip(means, means[1:])), means
    assert means[0] < 0.5 < means[2]
    with pytest.raises(InputError, match="style_strength"):
        model.stylize(content="a person walks forward", style="active", style_strength=2.0)


def test_the_target_band_is_the_clause_within_the_style():
    from smoogpt.refine.graded import within_style

    assert within_style(0.0, 0.05, (0.03, 0.09), 0.07) == (0.03, 0.05)        # they meet: the intersection
    assert within_style(-np.inf, 0.04, None, 0.07) == (-np.inf, 0.04)          # no style: the clause
    # they do not meet (a real active walk bounces; the words say no bounce): either is met,
    # and a motion outside both goes to the nearer one
    assert within_style(-np.inf, 0.04, (0.07, 0.1), 0.08) == (0.07, 0.1)
    assert within_style(-np.inf, 0.04, (0.07, 0.1), 0.03) == (-np.inf, 0.04)
    assert within_style(-np.inf, 0.04, (0.07, 0.1), 0.06) == (0.07, 0.1)


def test_an_elderly_walk_is_what_its_definition_says_and_reads_as_elderly(model):
    # Held out (no elderly take in the memory or the bands): the entry's words carry it. Its
    # definition ("slow, short shuffling steps on bent knees, arms swinging only a little") in
    # the describer's calibrated grades: a swing and steps in the lowest fifth of real walks,
    # knees in the most bent fifth. With "small swing" and "short steps" (grades that real
    # normal walks reach) the walk kept a normal arm swing and the style classifier of
    # `bench all` read it as feminine or normal.
    from smoogpt.evaluators.style_classifier import StyleClassifier
    from smoogpt.paths import ASSETS_DIR
    from smoogpt.refine.style_bands import statistic_of
    from smoogpt.text.grades import load_calibration

    entry = model.style_lexicon.lookup("elderly")
    assert "very small swing" in entry.parts["left_arm"] and "very short steps" in entry.parts["left_leg"]
    result = model.stylize(content="a person walks forward", style="elderly", seconds=6.0, seed=0)
    edges = load_calibration().edges["walk"]
    stats = measure(result.generation.joints)
    assert statistic_of(stats, "arm_swing") < edges["arm_swing"][0]
    assert statistic_of(stats, "step_length") < edges["step_length"][0]
    assert statistic_of(stats, "knee_flexion_deg") > edges["knee_flexion_deg"][-1]
    judge = StyleClassifier.from_pretrained(ASSETS_DIR / "evaluators" / "style_classifier")
    labels, probs = judge.predict([result.generation.features])
    assert labels[0] in ("elderly", "old"), dict(zip(judge.labels, probs[0].round(2)))


def test_an_uploaded_style_motion_gives_the_walk_of_its_nearest_style(model, monkeypatch, tmp_path):
    # Motion-guided: a chimpira bye-bye (standing, both hands waving above the head) as the style
    # of "walks forward". The upload's texts describe a bye-bye, so chimpira's real walks fit them
    # 5.3 below the best window; at retrieval's STYLE_MARGIN (4) a normal walk gave the body and
    # the judge of `bench all` read it as musical. Within UPLOAD_STYLE_MARGIN chimpira's walk does.
    from smoogpt import data, pipeline
    from smoogpt.evaluators.style_classifier import StyleClassifier
    from smoogpt.memory.retrieval import STYLE_MARGIN
    from smoogpt.paths import ASSETS_DIR
    from tests.conftest import convert_bandai_takes

    name = "byebye_chimpira_001"
    if (data.default_cache_dir() / "manifest.json").exists():
        take = next(t for t in data.load_takes("train", contents=("byebye",), styles=("chimpira",))
                    if t.take_id == f"dataset-1_{name}")
    else:
        take = convert_bandai_takes(1, {name: "train"}, tmp_path)[0]
    assert model.nearest_style(take.features)[0][0] == "chimpira"
    result = model.stylize(content="a person walks forward", style_motion=take.features, seconds=6.0, seed=0)
    sources = result.generation.retrieval["sources"]
    assert {sources[p]["style"] for p in ("root", "left_leg", "right_leg")} == {"chimpira"}
    judge = StyleClassifier.from_pretrained(ASSETS_DIR / "evaluators" / "style_classifier")
    labels, probs = judge.predict([result.generation.features])
    assert labels[0] == "chimpira", dict(zip(judge.labels, probs[0].round(2)))
    monkeypatch.setattr(pipeline, "UPLOAD_STYLE_MARGIN", STYLE_MARGIN)
    before = model.stylize(content="a person walks forward", style_motion=take.features, seconds=6.0, seed=0)
    assert before.generation.retrieval["sources"]["root"]["style"] != "chimpira"
