"""User studies: pairwise A/B comparisons of motion methods, stored votes, and a report.

    from smoogpt.study import load_study, prepare_clips, StudyStore, build_report
    study = load_study("assets/studies/example.yaml")              # definition.py
    manifest, _ = prepare_clips(study, cache_dir, pipeline, digest) # clips.py: render once, cached
    store = StudyStore.open("sqlite:///runs/studies/example/study.sqlite")  # storage.py (+ migrations/)
    report = build_report(study, store.answer_rows(study.id), store.participant_rows(study.id))  # report.py
    write_report(report, study, "out/study-report")

The participant and admin pages are in `ui/study.py`; the commands in
`smoogpt/cli/study_commands.py` (`python -m smoogpt study prepare|serve|report`); the
researcher's guide is docs/user_study.md.
"""

import importlib

# Imported on first use (PEP 562): `python -m smoogpt --help` should not pay for
# SQLAlchemy, scipy and matplotlib.
_EXPORTS = {
    "ClipManifest": "clips", "ClipsNotPreparedError": "clips", "checkpoint_digest": "clips",
    "load_manifest": "clips", "prepare_clips": "clips",
    "Criterion": "definition", "MethodSpec": "definition", "Prompt": "definition", "Study": "definition",
    "StudyDefinitionError": "definition", "load_study": "definition", "parse_study": "definition",
    "PlannedPair": "planning", "plan_participant": "planning", "williams_design": "planning",
    "StudyStore": "storage",
    "build_report": "report", "write_report": "report",
}


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'smoogpt.study' has no attribute {name!r}")
    return getattr(importlib.import_module(f"smoogpt.study.{_EXPORTS[name]}"), name)


__all__ = sorted(_EXPORTS)
