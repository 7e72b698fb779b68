"""User-study definitions, pair planning (counterbalancing), clip cache and the report's
numbers on a hand-made vote table. Storage is in test_study_storage.py, the server in
test_study_server.py; all use `make_files_study` from tests/study_helpers.py."""

from __future__ import annotations

import csv
import json
import math
import os
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path

os.environ.setdefault("LP_NUM_THREADS", "1")  # before any OpenGL context exists

import numpy as np
import pytest
from PIL import Image

from smoogpt.render import synthetic_walk
from smoogpt.skeleton import PARENTS
from smoogpt.study import clips as study_clips
from smoogpt.study.clips import ClipsNotPreparedError, broken_motion, clip_key, load_manifest, prepare_clips
from smoogpt.study.definition import StudyDefinitionError, load_study, parse_study
from smoogpt.study.planning import group_pool, plan_participant, williams_design
from smoogpt.study.report import build_report, preference_chart, write_report
from tests.study_helpers import CRITERIA, make_files_study

REPO = Path(__file__).resolve().parents[1]
def _parse(**changes):
    raw = {"title": "t", "methods": {"a": {"run": "smoogpt"}, "b": {"run": "global-text"}},
           "prompts": [{"id": "p1", "content": "a person walks", "style": "old"},
                       {"id": "p2", "content": "a person waves", "style": "proud"}]}
    raw.update(changes)
    return parse_study(raw)


# --- definitions -----------------------------------------------------------------------------
def test_example_study_file_is_valid():
    study = load_study(REPO / "assets" / "studies" / "example.yaml")
    assert study.id == "example" and len(study.prompts) == 6
    assert study.comparisons == (("smoogpt", "no-compose"), ("smoogpt", "global"))
    assert study.criterion_ids == CRITERIA                       # the paper's three by default
    assert study.groups == ((("smoogpt", "no-compose"),), (("smoogpt", "global"),))


def test_defaults_and_json(tmp_path):
    study = load_study(make_files_study(tmp_path))
    assert study.comparisons == (("x", "y"),) and study.methods["x"].kind == "files"
    assert study.methods["x"].files["walk"] == tmp_path / "x_walk.npy"
    assert study.label("x") == "forward" and study.assignment == "between"


@pytest.mark.parametrize("changes, message", [
    ({"colour": "red"}, "unknown key(s) ['colour']"),
    ({"methods": {"a": {"run": "smoogpt"}, "b": {"run": "magic"}}}, "unknown run 'magic'"),
    ({"methods": {"a": {"run": "smoogpt"}, "b": {"files": {"p1": "nowhere.npy", "p2": "x.npy"}}}}, "no such file"),
    ({"methods": {"a": {"run": "smoogpt"}, "b": {"run": "smoogpt", "files": {}}}}, "exactly one of 'run'"),
    ({"methods": {"a": {"run": "smoogpt"}}}, "at least two method"),
    ({"prompts": [{"id": "p1", "content": "walk"}]}, "exactly one of 'style'"),
    ({"prompts": [{"id": "P 1", "content": "walk", "style": "old"}]}, "lower-case"),
    ({"pairs_per_participant": 3}, "only 2 distinct pairs"),
    ({"video_size": [100, 100]}, "multiple of 16"),
    ({"seconds": 0}, "seconds must be"),
    ({"comparisons": [["a", "a"]]}, "with itself"),
    ({"comparisons": [["a", "c"]]}, "unknown method 'c'"),
    ({"criteria": [{"id": "x", "question": "q"}, {"id": "x", "question": "r"}]}, "appears twice"),
    ({"attention_checks": True}, "'attention_checks' must be a whole number"),
])
def test_bad_definitions_are_refused_with_the_key(changes, message):
    with pytest.raises(StudyDefinitionError) as caught:
        _parse(**changes)
    assert message in str(caught.value)


def test_global_text_cannot_take_a_style_motion(tmp_path):
    np.save(tmp_path / "style.npy", synthetic_walk(20))
    with pytest.raises(StudyDefinitionError, match="global-text.*needs a style text"):
        parse_study({"title": "t", "methods": {"a": {"run": "smoogpt"}, "b": {"run": "global-text"}},
                     "prompts": [{"id": "p", "content": "walk", "style_motion": "style.npy"}]}, base_dir=tmp_path)


def test_bad_files_are_refused(tmp_path):
    (tmp_path / "s.txt").write_text("title: x")
    with pytest.raises(StudyDefinitionError, match="must end in .yaml"):
        load_study(tmp_path / "s.txt")
    (tmp_path / "s.yaml").write_text("title: [unclosed")
    with pytest.raises(StudyDefinitionError, match="not valid YAML"):
        load_study(tmp_path / "s.yaml")
    with pytest.raises(StudyDefinitionError, match="no such study file"):
        load_study(tmp_path / "missing.json")


def test_digest_follows_content_and_files(tmp_path):
    path = make_files_study(tmp_path)
    first = load_study(path).digest
    assert load_study(path).digest == first
    np.save(tmp_path / "y_walk.npy", synthetic_walk(24))           # a method's file changed
    assert load_study(path).digest != first
    assert _parse().digest != _parse(seed=1).digest


# --- planning -----------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6, 7])
def test_williams_design_is_a_carryover_balanced_latin_square(n):
    rows = williams_design(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    repeats = len(rows) // n
    for position in range(n):
        assert Counter(row[position] for row in rows) == {s: repeats for s in range(n)}
    if n > 1:   # every ordered pair of neighbours appears equally often
        neighbours = Counter((row[i], row[i + 1]) for row in rows for i in range(n - 1))
        assert set(neighbours.values()) == {len(rows) * (n - 1) // (n * (n - 1))}
        assert len(neighbours) == n * (n - 1)


def _counterbalance_study(tmp_path, assignment="between"):
    folder = tmp_path / assignment
    path = make_files_study(folder, prompts=("p1", "p2", "p3", "p4", "p5"), pairs=4, checks=2)
    raw = json.loads(path.read_text())
    walk = synthetic_walk(20)
    for p in raw["methods"]["x"]["files"]:
        np.save(folder / f"z_{p}.npy", walk * 0.9)
    raw["methods"]["z"] = {"files": {p: f"z_{p}.npy" for p in raw["methods"]["x"]["files"]}}
    raw["assignment"] = assignment
    path.write_text(json.dumps(raw))
    return load_study(path)


def test_plans_are_balanced_over_participants(tmp_path):
    study = _counterbalance_study(tmp_path)
    groups = len(study.groups)
    assert groups == 2                                           # x vs y, x vs z
    pool = len(group_pool(study, 0))                             # 5 prompts
    rows = len(williams_design(pool))                            # 10 (odd pool)
    participants = groups * 2 * rows * 3                         # three double blocks per group
    plans = [plan_participant(study, s) for s in range(participants)]
    assert plans[7] == plan_participant(study, 7)                # a pure function of the number
    for group in range(groups):
        members = [plans[s] for s in range(group, participants, groups)]
        positions, sides = Counter(), Counter()
        for plan in members:
            shown = [p for p in plan if p.kind == "pair"]
            assert len(shown) == study.pairs_per_participant
            assert len({p.pair_key for p in shown}) == len(shown)   # no pair twice
            comparison = study.groups[group][0]
            assert all({p.left_method, p.right_method} == set(comparison) for p in shown)
            first_left = sum(p.left_method == comparison[0] for p in shown)
            assert abs(2 * first_left - len(shown)) <= 1             # sides balanced within a participant
            for order, p in enumerate(shown):
                positions[(p.prompt_id, order)] += 1
                sides[(p.prompt_id, order, p.left_method)] += 1
        # Every prompt at every position equally often, and at each position as often left as right.
        assert set(positions.values()) == {len(members) // pool}
        assert len(positions) == pool * study.pairs_per_participant
        for prompt_id, order in positions:
            left_first, left_second = (sides[(prompt_id, order, m)] for m in study.groups[group][0])
            assert left_first == left_second
    # Participant numbers alternate between the groups.
    assert all(any("y" in (p.left_method, p.right_method) for p in plan) == (s % 2 == 0)
               for s, plan in enumerate(plans))


def test_attention_checks_are_placed_and_balanced(tmp_path):
    study = _counterbalance_study(tmp_path)
    broken_sides = Counter()
    for s in range(60):
        plan = plan_participant(study, s)
        checks = [p for p in plan if p.kind == "check"]
        assert len(plan) == study.pairs_per_participant + study.attention_checks
        assert [p.position for p in plan] == list(range(len(plan)))
        assert len(checks) == 2 and plan[0].kind == "pair"
        assert all(c.left_method == c.right_method == "x" for c in checks)      # the group's first method
        assert sorted(c.broken_side for c in checks) == ["A", "B"]
        broken_sides.update(c.position for c in checks)
    assert 0 not in broken_sides and len(broken_sides) >= 4                   # spread over positions


def test_within_assignment_mixes_comparisons(tmp_path):
    study = _counterbalance_study(tmp_path, "within")
    assert len(study.groups) == 1 and len(group_pool(study, 0)) == 10
    seen = Counter(frozenset((p.left_method, p.right_method)) for s in range(20)
                   for p in plan_participant(study, s) if p.kind == "pair")
    assert seen[frozenset("xy")] == seen[frozenset("xz")] == 40


# --- clips ----------------------------------------------------------------------------------------
def test_broken_motion_is_obviously_broken():
    walk = synthetic_walk(40)
    broken = broken_motion(walk, seed=1)
    assert broken.shape == walk.shape
    def bone_length_spread(joints):   # relative spread of each bone's length over time
        bones = np.linalg.norm(joints[:, 1:] - joints[:, list(PARENTS[1:])], axis=-1)
        return (bones.std(axis=0) / bones.mean(axis=0)).mean()

    def acceleration(joints):
        return np.linalg.norm(np.diff(joints, n=2, axis=0), axis=-1).mean()

    assert bone_length_spread(walk) < 0.01 < 0.2 < bone_length_spread(broken)
    assert acceleration(broken) > 10 * acceleration(walk)
    assert np.array_equal(broken, broken_motion(walk, seed=1))


def test_clip_keys_are_content_addresses(tmp_path):
    study = _parse()
    method, prompt = study.methods["a"], study.prompts[0]
    key = clip_key(study, method, prompt, "model-1")
    assert key == clip_key(_parse(), method, prompt, "model-1")
    assert key != clip_key(study, method, prompt, "model-2")                      # checkpoint digest
    assert key != clip_key(study, study.methods["b"], prompt, "model-1")          # method
    assert key != clip_key(study, method, study.prompts[1], "model-1")            # prompt
    assert key != clip_key(_parse(seconds=5.0), method, prompt, "model-1")        # length
    assert key != clip_key(_parse(seed=4), _parse(seed=4).methods["a"], _parse(seed=4).prompts[0], "model-1")


def test_prepare_renders_once_and_the_manifest_checks_files(tmp_path):
    study = load_study(make_files_study(tmp_path / "s"))
    cache = tmp_path / "cache"
    with pytest.raises(ClipsNotPreparedError, match="study prepare"):
        load_manifest(cache, study)
    manifest, counts = prepare_clips(study, cache, progress=False)
    # 2 methods × 3 prompts + broken copies of x's 3 clips.
    assert counts == {"rendered": 9, "reused": 0}
    assert load_manifest(cache, study).keys() == manifest.keys() and len(manifest.keys()) == 9
    video = study_clips.clip_path(cache, manifest.clip("x", "walk"))
    assert video.read_bytes()[4:8] == b"ftyp"
    assert prepare_clips(study, cache, progress=False)[1] == {"rendered": 0, "reused": 9}
    video.unlink()
    with pytest.raises(ClipsNotPreparedError, match="missing"):
        load_manifest(cache, study)
    assert prepare_clips(study, cache, progress=False)[1] == {"rendered": 1, "reused": 8}


# --- report on a hand-made vote table -------------------------------------------------------------
def _answer(participant, position, left, right, choices, kind="pair", broken_side=None, prompt="walk"):
    return {"participant": participant, "sequence": int(participant[1:]), "group_index": 0, "completed_at": None,
            "position": position, "kind": kind, "prompt_id": prompt, "left_method": left, "right_method": right,
            "broken_side": broken_side, "choices": dict(zip(CRITERIA, choices)), "comment": "",
            "created_at": datetime(2025, 1, 1, tzinfo=timezone.utc), "idempotency_key": f"{participant}-{position}"}


def _vote_table():
    """Four good participants (p0-p3) with 10 judgements each, and p4 who fails a check and
    always prefers y. Counted: content x 28 of 40 (6+7+7+8); style 20 of 40; realism 38 of 40."""
    rows, people = [], []
    for n in range(4):
        pid = f"p{n}"
        for position in range(10):
            left, right = ("x", "y") if position % 2 == 0 else ("y", "x")
            want = ["x" if position < 7 + (n == 3) - (n == 0) else "y",
                    "x" if position < 5 else "y", "x" if position != 9 or n % 2 == 0 else "y"]
            choices = ["A" if w == left else "B" for w in want]
            rows.append(_answer(pid, position, left, right, choices))
        rows.append(_answer(pid, 10, "x", "x", ["A", "A", "A"], kind="check", broken_side="B"))
        people.append({"participant": pid, "sequence": n, "group_index": 0, "answered": 11, "total": 11})
    for position in range(10):
        rows.append(_answer("p4", position, "x", "y", ["B", "B", "B"]))
    rows.append(_answer("p4", 10, "x", "x", ["B", "A", "A"], kind="check", broken_side="B"))
    people.append({"participant": "p4", "sequence": 4, "group_index": 0, "answered": 11, "total": 11})
    people.append({"participant": "p5", "sequence": 5, "group_index": 0, "answered": 0, "total": 11})
    return rows, people


def _exact_two_sided_p(k: int, n: int) -> float:
    pmf = [math.comb(n, i) / 2 ** n for i in range(n + 1)]
    return min(1.0, sum(p for p in pmf if p <= pmf[k] * (1 + 1e-7)))


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def test_report_numbers_on_a_hand_made_vote_table(tmp_path):
    study = load_study(make_files_study(tmp_path))
    rows, people = _vote_table()
    report = build_report(study, rows, people)
    assert report.excluded == ["p4"]
    assert report.participants == {"started": 6, "started_without_answers": 1, "completed": 5, "excluded": 1,
                                   "included": 4, "answers": 55, "attention_checks_answered": 5,
                                   "include_incomplete": False}
    by_criterion = {r["criterion"]: r for r in report.rates}
    expected = {"content": 28, "style": 20, "realism": 38}
    for criterion, wins in expected.items():
        r = by_criterion[criterion]
        assert (r["method"], r["other"], r["wins"], r["n"]) == ("x", "y", wins, 40)
        assert r["win_rate"] == pytest.approx(wins / 40)
        low, high = _wilson(wins, 40)
        assert (r["ci_low"], r["ci_high"]) == (pytest.approx(low, abs=1e-9), pytest.approx(high, abs=1e-9))
        assert r["p_value"] == pytest.approx(_exact_two_sided_p(wins, 40), rel=1e-9)
    assert by_criterion["style"]["p_value"] == pytest.approx(1.0)
    assert by_criterion["realism"]["p_value"] < 1e-8
    # Golden values, for a reader: 28/40 → 70.0% [54.6, 81.9], p = 0.0166.
    assert (round(by_criterion["content"]["ci_low"], 3), round(by_criterion["content"]["ci_high"], 3)) == (0.546, 0.819)
    assert round(by_criterion["content"]["p_value"], 4) == 0.0166

    # With p4 kept (more failures allowed), their ten votes for y count.
    lenient = build_report(load_study(make_files_study(tmp_path / "lenient", extra={"max_attention_failures": 1})),
                           rows, people)
    assert lenient.excluded == [] and {r["criterion"]: r["n"] for r in lenient.rates} == dict.fromkeys(CRITERIA, 50)
    assert {r["criterion"]: r["wins"] for r in lenient.rates} == expected


def test_report_files(tmp_path):
    study = load_study(make_files_study(tmp_path / "s"))
    rows, people = _vote_table()
    paths = write_report(build_report(study, rows, people), study, tmp_path / "out")
    with paths["answers.csv"].open() as handle:
        table = list(csv.DictReader(handle))
    assert len(table) == len(rows) * len(CRITERIA)
    p4 = [r for r in table if r["participant"] == "p4"]
    assert {r["participant_excluded"] for r in p4} == {"1"}
    assert [r["check_passed"] for r in p4 if r["kind"] == "check"] == ["0"] * 3
    assert {r["chosen_method"] for r in p4 if r["kind"] == "check" and r["criterion"] == "content"} == {"broken"}
    rates = list(csv.DictReader(paths["win_rates.csv"].open()))
    assert [(r["criterion"], r["wins"], r["n"]) for r in rates] == [("content", "28", "40"), ("style", "20", "40"),
                                                                    ("realism", "38", "40")]
    assert json.loads(paths["report.json"].read_text())["excluded_participants"] == ["p4"]
    assert "70.0%" in paths["report.md"].read_text()
    with Image.open(paths["preferences.png"]) as image:
        assert image.size[0] > 500 and image.size[1] > 150
        colours = image.convert("RGB").getcolors(1 << 20)
    assert any(c[1] == (0x2f, 0x6d, 0xb3) for c in colours)                  # the bars were drawn


def _drawn_chart(monkeypatch, report, study, path):
    """The matplotlib figure preference_chart saves, for looking at its bars and texts."""
    from matplotlib.figure import Figure

    drawn, save = [], Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: (drawn.append(self),
                                                                          save(self, *args, **kwargs))[1])
    preference_chart(report, study, path)
    return drawn[0]


def test_a_comparison_without_answers_is_drawn_empty_and_reported_as_n_0(tmp_path, monkeypatch):
    """x vs z has no answers: no bar and no interval (a 50/50 bar read as a tie), a "no
    answers" label, and n = 0 without a share in report.md, report.json and win_rates.csv."""
    study = _counterbalance_study(tmp_path)                      # comparisons x vs y and x vs z
    rows, people = _vote_table()                                 # answers for x vs y only
    report = build_report(study, rows, people)
    figure = _drawn_chart(monkeypatch, report, study, tmp_path / "chart.png")
    answered, empty = figure.axes[:2]
    assert empty.get_title() == "forward vs z"
    assert len(answered.patches) == 2 * len(CRITERIA) and answered.containers
    assert len(empty.patches) == 0 and len(empty.containers) == 0  # no bars, no error bars
    assert [t.get_text() for t in empty.texts] == ["no answers (n = 0)"] * len(CRITERIA)
    assert [leg.get_text() for leg in empty.get_legend().get_texts()] == ["forward", "z"]

    paths = write_report(report, study, tmp_path / "out")
    lines = paths["report.md"].read_text().splitlines()
    assert "| forward vs z | content | no answers (n = 0) | — | 0 | — |" in lines
    assert "| forward vs backward | content | 70.0% | 54.6–81.9% | 40 | 0.0166 |" in lines
    def refuse(constant):
        raise AssertionError(f"{constant} in report.json")
    rates = json.loads(paths["report.json"].read_text(), parse_constant=refuse)["win_rates"]
    empty_rates = [r for r in rates if r["other"] == "z"]
    assert [(r["n"], r["wins"], r["win_rate"], r["ci_low"], r["ci_high"], r["p_value"]) for r in empty_rates] == \
        [(0, 0, None, None, None, None)] * len(CRITERIA)
    csv_rows = [r for r in csv.DictReader(paths["win_rates.csv"].open()) if r["other"] == "z"]
    assert {(r["n"], r["win_rate"], r["p_value"]) for r in csv_rows} == {("0", "", "")}


def test_chart_title_is_the_question_with_a_pluralised_count(tmp_path, monkeypatch):
    study = load_study(make_files_study(tmp_path, extra={"title": "Which motion is better?"}))
    rows, people = _vote_table()
    one = build_report(study, [r for r in rows if r["participant"] == "p0"], people[:1])
    assert _drawn_chart(monkeypatch, one, study, tmp_path / "one.png")._suptitle.get_text() == \
        "Which motion is better?\n1 participant counted, 0 excluded"
    assert write_report(one, study, tmp_path / "one")["report.md"].read_text().splitlines()[2].startswith(
        "1 participant started (0 without answering, never counted), 1 completed")
    two = build_report(study, [r for r in rows if r["participant"] in ("p0", "p1")], people[:2])
    assert _drawn_chart(monkeypatch, two, study, tmp_path / "two.png")._suptitle.get_text() == \
        "Which motion is better?\n2 participants counted, 0 excluded"


def test_participants_without_answers_never_count(tmp_path):
    """p5 consented and answered nothing; p6 answered two of eleven pairs. Only p6 is added
    by include_incomplete, and the report says one participant started without answering."""
    study = load_study(make_files_study(tmp_path))
    rows, people = _vote_table()
    rows += [_answer("p6", position, "x", "y", ["A", "A", "A"]) for position in range(2)]
    people.append({"participant": "p6", "sequence": 6, "group_index": 0, "answered": 2, "total": 11})
    strict, lenient = build_report(study, rows, people), build_report(study, rows, people, include_incomplete=True)
    assert (strict.participants["included"], lenient.participants["included"]) == (4, 5)
    assert strict.participants["started_without_answers"] == lenient.participants["started_without_answers"] == 1
    assert {r["criterion"]: r["n"] for r in lenient.rates} == dict.fromkeys(CRITERIA, 42)
    markdown = write_report(lenient, study, tmp_path / "out")["report.md"].read_text()
    assert ("7 participants started (1 without answering, never counted), 5 completed, 1 excluded by attention "
            "checks, 5 counted (including incomplete ones).") in markdown
