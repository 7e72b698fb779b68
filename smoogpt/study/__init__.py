"""User studies: pairwise A/B comparisons of motion methods, stored votes, and a report.

    from smoogpt.study import load_study, prepare_clips, StudyStore, build_report
    study = load_study("assets/studies/example.yaml")              # definition.py
    manifest, _ = prepare_clips(study, cache_dir, pipeline, digest) # clips.py: render once, cached
    store = StudyStore.open("sqlite:///runs/studies/example/study.sqlite")  # storage.py (+ migrations/)
    report = build_report(study, store.answer_rows(study.id), store.participant_rows(study.id))  # report.py

The participant and admin pages are in `ui/study.py`; the commands in
`smoogpt/cli/study_commands.py` (`python -m smoogpt study prepare|serve|report`); the
researcher's guide is docs/user_study.md.
"""

from smoogpt.study.clips import ClipManifest, ClipsNotPreparedError, checkpoint_digest, load_manifest, prepare_clips
from smoogpt.study.definition import Criterion, MethodSpec, Prompt, Study, StudyDefinitionError, load_study, parse_study
from smoogpt.study.planning import PlannedPair, plan_participant, williams_design
from smoogpt.study.storage import StudyStore


def build_report(*args, **kwargs):
    """See smoogpt.study.report.build_report (imported lazily: it pulls in scipy and matplotlib)."""
    from smoogpt.study.report import build_report as build

    return build(*args, **kwargs)


__all__ = ["ClipManifest", "ClipsNotPreparedError", "Criterion", "MethodSpec", "PlannedPair", "Prompt", "Study",
           "StudyDefinitionError", "StudyStore", "build_report", "checkpoint_digest", "load_manifest", "load_study",
           "parse_study", "plan_participant", "prepare_clips", "williams_design"]
