"""The app's timeline panel: several actions in a row, played as one motion (smoogpt/timeline.py).

    with gr.Accordion("Timeline"):
        timeline_panel(pipeline, workspace)

Type a sentence with sequence words and press **Split** (one row per action), or edit the rows:
content, seconds and an optional style of its own; add, remove and move rows. **Make the
timeline** generates every segment and joins them; the video, BVH and .npy are of the whole.
Behind **Part texts of one segment**: a segment's six texts, editable, and **Regenerate this
segment**, which makes that segment again while every other one is kept as it was.
Endpoints: /timeline_split, /timeline_make, /timeline_regenerate.

"Do it all" (and /stylize) with a content sentence of several actions in sequence ("walks
forward, then turns left, then waves") plays them as a timeline too (`play_sequence`): one
segment per action, each the page's Length long, the style and settings of the page; the
result's video, viewer and downloads are the whole sequence, and this panel is filled with its
segments (`fill_from_session`) to edit and regenerate them.
"""

from __future__ import annotations

import json

import gradio as gr
import numpy as np

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.timeline import (DEFAULT_SEGMENT_SECONDS, MAX_SEGMENTS, MAX_TIMELINE_SECONDS, Segment, Timeline,
                              generate_timeline, regenerate_segment, seconds_per_action)
from smoogpt.timing import Timer
from smoogpt.pipeline import check_seconds
from smoogpt.text.sequence import quarter_turn
from ui.handlers import (FILMSTRIP_FRAMES, GENERATION_SLOTS, MAX_STYLE_STRENGTH, MIN_STYLE_STRENGTH, SINGLE_VIDEO_SIZE,
                         Outputs, _loaded, check_range, check_seed, user_facing_errors)

HEADERS = ["content", "seconds", "style (empty: the timeline's)"]
EXAMPLE = "a person walks forward, then turns left, then waves with the right hand"
VIDEO_SIZE = (640, 480)


def _rows(value) -> list[list]:
    """The dataframe's value (a pandas frame, a dict or a list of rows) → rows of three cells."""
    if value is None:
        return []
    if hasattr(value, "values") and hasattr(value, "columns"):
        value = value.values.tolist()
    elif isinstance(value, dict) and "data" in value:
        value = value["data"]
    rows = []
    for row in value:
        cells = list(row) + [""] * (3 - len(row))
        if any(str(c).strip() for c in cells[:1] if c is not None):
            rows.append(cells[:3])
    return rows


def split_rows(text: str, seconds: float = DEFAULT_SEGMENT_SECONDS) -> list[list]:
    """A sentence → one row per action (the splitter of smoogpt.text.sequence)."""
    timeline = Timeline.from_text(text or "", seconds=float(seconds))
    return [[s.content, s.seconds, ""] for s in timeline.segments]


def timeline_from_rows(rows, style: str, seed) -> Timeline:
    """Rows of (content, seconds, own style) → a checked Timeline."""
    rows = _rows(rows)
    if not rows:
        raise InputError("the timeline has no segments: split a sentence or add a row")
    segments = []
    for i, (content, seconds, own_style) in enumerate(rows):
        try:
            seconds = float(seconds)
        except (TypeError, ValueError):
            raise InputError(f"segment {i + 1}: seconds must be a number, got {seconds!r}") from None
        own_style = str(own_style).strip() if own_style is not None else ""
        try:
            segments.append(Segment(content=str(content), seconds=seconds, style=own_style or None))
        except InputError as error:
            raise InputError(f"segment {i + 1}: {error}") from None
    try:
        seed = int(seed or 0)
    except (TypeError, ValueError):
        raise InputError(f"the seed must be an integer, got {seed!r}") from None
    return Timeline(tuple(segments), style=(style or "").strip() or None, seed=seed)


def move_row(rows, index, offset: int) -> list[list]:
    rows = _rows(rows)
    i = int(index or 1) - 1
    j = i + offset
    if not (0 <= i < len(rows) and 0 <= j < len(rows)):
        raise InputError(f"there is no segment {i + 1} to move {'up' if offset < 0 else 'down'}")
    rows[i], rows[j] = rows[j], rows[i]
    return rows


def remove_row(rows, index) -> list[list]:
    rows = _rows(rows)
    i = int(index or 1) - 1
    if not 0 <= i < len(rows):
        raise InputError(f"there is no segment {i + 1} to remove")
    return rows[:i] + rows[i + 1:]


def add_row(rows) -> list[list]:
    rows = _rows(rows)
    if len(rows) >= MAX_SEGMENTS:
        raise InputError(f"a timeline holds at most {MAX_SEGMENTS} segments")
    return rows + [["a person stands still", DEFAULT_SEGMENT_SECONDS, ""]]


def summary_markdown(result) -> str:
    lines = [f"**{len(result.segments)} segments, {result.seconds:.1f} s** (generated in "
             f"{result.timings.get('total', 0):.1f} s). Joins are made in the part tokenizer's latent space, "
             "feet kept planted, the root carried on.", "", "| # | content | from – to (s) | read as |",
             "|---|---|---|---|"]
    for k, (made, (start, end)) in enumerate(zip(result.segments, result.spans)):
        st = made.stylization
        read = (st.content.understanding or {}).get("content") if st is not None else "your part texts"
        lines.append(f"| {k + 1} | {made.segment.content or 'part texts'} | {start / sk.FPS:.1f} – {end / sk.FPS:.1f}"
                     f" | {read or '—'} |")
    return "\n".join(lines)


def export(workspace, result, render: bool = True) -> tuple[str | None, list[str]]:
    """The whole motion's video, BVH, .npy and texts JSON in a fresh request folder."""
    from smoogpt.motion.bvh import write_bvh

    folder = workspace.new_request_dir()
    files = []
    video = None
    if render:
        from smoogpt.render import render_video

        video = str(render_video(result.joints, folder / "smoogpt_timeline.mp4", size=VIDEO_SIZE))
        files.append(video)
    write_bvh(folder / "smoogpt_timeline.bvh", result.joints)
    np.save(folder / f"smoogpt_timeline_features{sk.FEATURE_DIM}.npy", result.features)
    np.save(folder / "smoogpt_timeline_joints.npy", result.joints)
    (folder / "smoogpt_timeline.json").write_text(json.dumps(result.texts_json(), indent=2, ensure_ascii=False) + "\n")
    files += [str(folder / n) for n in ("smoogpt_timeline.bvh", f"smoogpt_timeline_features{sk.FEATURE_DIM}.npy",
                                        "smoogpt_timeline_joints.npy", "smoogpt_timeline.json")]
    return video, files


def segment_texts(result, index) -> list[str]:
    if result is None:
        raise InputError("make the timeline first")
    i = int(index or 1) - 1
    if not 0 <= i < len(result.segments):
        raise InputError(f"there is no segment {i + 1}")
    return [result.segments[i].texts[p] for p in sk.PART_NAMES]


# --- "Do it all" with a sequence sentence -----------------------------------------------------
def sequence_of(content: dict | None) -> list[str] | None:
    """The actions of a reasoned content sentence that names several in sequence (the content
    reasoner's `details["sequence"]`), or None: one action, or a motion upload."""
    if not content or content.get("motion"):
        return None
    pieces = ((content.get("understanding") or {}).get("details") or {}).get("sequence")
    return list(pieces) if pieces and len(pieces) > 1 else None


def sequence_note(pieces: list[str], result=None) -> str:
    """What the page says about a sentence played as a timeline (listing its segments)."""
    if result is not None:
        listed = "; ".join(f"{k + 1}. {made.segment.content} ({start / sk.FPS:.1f}–{end / sk.FPS:.1f} s)"
                           for k, (made, (start, end)) in enumerate(zip(result.segments, result.spans)))
    else:
        listed = "; ".join(f"{k + 1}. {quarter_turn(piece)}" for k, piece in enumerate(pieces))
    return (f"The sentence was split into {len(pieces)} segments, played one after another as one motion: {listed}. "
            "Edit them (content, seconds, style, part texts) in the **Timeline** panel under Step 3. The part texts "
            "of Steps 1–2 are the sentence read as one clip (what **3 · Generate** makes).")


def with_sequence_note(content: dict, pieces: list[str]) -> dict:
    """A copy of the reasoned content whose note (shown under Step 1) says the sentence was
    played as a timeline, in place of the reasoner's "this is one clip of it"."""
    understanding = dict(content.get("understanding") or {})
    note = understanding.get("note") or ""
    kept = note.split(" The sentence holds ")[0] if " The sentence holds " in note else note
    understanding["note"] = f"{kept} {sequence_note(pieces)}".strip()
    return {**content, "understanding": understanding}


class TimelineDraft:
    """A sentence's timeline before its video and files exist (the counterpart of
    ui.handlers.Draft): the viewer's joints and the texts at once, `publish()` renders and exports."""

    def __init__(self, session: dict, result, timings: dict[str, float], workspace):
        from ui.viewer import viewer_payload

        self._session, self.result, self._workspace = session, result, workspace
        self.timings = dict(timings)
        self.viewer = viewer_payload(result.joints)
        pieces = [made.segment.content for made in result.segments]
        self.texts_markdown = (f"**Result {session.get('result_count', 1)}** ({len(pieces)} actions in sequence, "
                               f"played as one motion) — {result.seconds:.1f} s, seed {result.timeline.seed}. "
                               f"{sequence_note(pieces, result)}"
                               f"\n\n{summary_markdown(result)}")

    def texts_json(self) -> dict:
        content = self._session.get("content")
        if content and sequence_of(content):   # its note says it was played as this timeline, not one clip
            content = with_sequence_note(content, sequence_of(content))
        return {"content": content, "style": self._session.get("style"),
                "sequence": [made.segment.content for made in self.result.segments],
                "timeline": self.result.texts_json()}

    def publish(self, progress=None) -> Outputs:
        from smoogpt.motion.bvh import write_bvh
        from smoogpt.render import filmstrip_png, render_video

        progress = progress or (lambda *a, **k: None)
        timings: dict[str, float] = {}
        folder = self._workspace.new_request_dir()
        joints = self.result.joints
        progress(0.6, desc="Rendering the skeleton video of the whole sequence")
        with Timer(timings, "render_video", 3):
            video = render_video(joints, folder / "smoogpt_result.mp4", size=SINGLE_VIDEO_SIZE)
        with Timer(timings, "filmstrip", 3):
            filmstrip = filmstrip_png(joints, folder / "smoogpt_filmstrip.png", n=FILMSTRIP_FRAMES)
        progress(0.92, desc="Writing BVH, .npy and JSON downloads")
        with Timer(timings, "export", 3):
            write_bvh(folder / "smoogpt_result.bvh", joints)
            np.save(folder / f"smoogpt_result_features{sk.FEATURE_DIM}.npy", self.result.features)
            np.save(folder / "smoogpt_result_joints.npy", joints)
            texts = self.texts_json()
            (folder / "smoogpt_texts.json").write_text(json.dumps(texts, indent=2, ensure_ascii=False) + "\n",
                                                       encoding="utf-8")
            files = [str(video)] + [str(folder / n) for n in (
                "smoogpt_result.bvh", f"smoogpt_result_features{sk.FEATURE_DIM}.npy", "smoogpt_result_joints.npy",
                "smoogpt_texts.json")]
        progress(1.0, desc="Done")
        return Outputs(str(video), str(filmstrip), files, self.texts_markdown, texts,
                       {**self.timings, **timings}, self.viewer)


def play_sequence(handlers, session: dict, pieces: list[str], style_from: str, style_text: str | None, seconds,
                  seed, temperature, style_strength, generator, style_amount, progress=None,
                  render: bool = True) -> Outputs | TimelineDraft:
    """The sentence's actions as one timeline (each `seconds` long: seconds_per_action), with
    the page's style (text, or the session's uploaded style motion) and settings; the session
    remembers it (for this panel) and has no one-clip result to regenerate parts of."""
    progress = progress or (lambda *a, **k: None)
    seed = check_seed(seed)
    each = seconds_per_action(check_seconds(seconds), len(pieces))
    temperature, _ = handlers._sampling(temperature, 1)
    style_strength = check_range(style_strength, "the style strength", MIN_STYLE_STRENGTH, MAX_STYLE_STRENGTH)
    config = handlers._config(generator, temperature, style_strength, style_amount)
    style_motion = _loaded(session.get("style_motion")) if style_from == "motion file" else None
    timeline = Timeline(tuple(Segment(content=quarter_turn(piece), seconds=each) for piece in pieces),
                        style=None if style_motion is not None else (style_text or "").strip() or None,
                        seed=seed, style_motion=style_motion)
    timings: dict[str, float] = {}
    progress(0.1, desc=f"Generating {len(pieces)} segments and joining them")
    with GENERATION_SLOTS, Timer(timings, "timeline", 3):
        result = generate_timeline(handlers.pipeline, timeline, config)
    session["results"] = []
    session["timeline"] = result
    session["seconds"] = result.seconds
    session["result_count"] = session.get("result_count", 0) + 1
    draft = TimelineDraft(session, result, timings, handlers.workspace)
    return draft.publish(progress) if render else draft


def timeline_panel(pipeline, workspace) -> dict:
    """The panel's components and events, inside the caller's Blocks context → the components
    that "Do it all" fills with a sentence's timeline (`fill_from_session`)."""
    gr.Markdown("Lay several actions out in time (up to "
                f"{MAX_TIMELINE_SECONDS:g} s, {MAX_SEGMENTS} segments); they play as one motion.")
    with gr.Row():
        sentence = gr.Textbox(value=EXAMPLE, label="A sentence with sequence words (then, after that, and finally)",
                              scale=6, elem_id="timeline-sentence")
        split_button = gr.Button("Split into segments", scale=1, elem_id="timeline-split")
    rows = gr.Dataframe(value=split_rows(EXAMPLE), headers=HEADERS, datatype=["str", "number", "str"],
                        col_count=(3, "fixed"), interactive=True, label="Segments (edit any cell)",
                        elem_id="timeline-rows")
    with gr.Row():
        row_index = gr.Number(value=1, precision=0, minimum=1, label="segment #", scale=1, elem_id="timeline-index")
        add_button = gr.Button("Add", scale=1, elem_id="timeline-add")
        remove_button = gr.Button("Remove #", scale=1, elem_id="timeline-remove")
        up_button = gr.Button("Move # up", scale=1, elem_id="timeline-up")
        down_button = gr.Button("Move # down", scale=1, elem_id="timeline-down")
    with gr.Row():
        style = gr.Textbox(value="normal", label="Style of every segment without its own", scale=4,
                           elem_id="timeline-style")
        seed = gr.Number(value=0, precision=0, minimum=0, label="Seed", scale=1, elem_id="timeline-seed")
        make_button = gr.Button("▶ Make the timeline", variant="primary", scale=2, elem_id="timeline-make")
    video = gr.Video(label="The whole timeline", autoplay=True, elem_id="timeline-video")
    summary = gr.Markdown(elem_id="timeline-summary")
    downloads = gr.File(label="Downloads (the whole motion)", file_count="multiple", interactive=False,
                        elem_id="timeline-downloads")
    state = gr.State(None)
    with gr.Accordion("Part texts of one segment (edit, then regenerate only that segment)", open=False,
                      elem_id="timeline-parts"):
        with gr.Row():
            part_index = gr.Number(value=1, precision=0, minimum=1, label="segment #", elem_id="timeline-part-index")
            load_button = gr.Button("Show its texts", elem_id="timeline-load")
        boxes = [gr.Textbox(label=sk.PART_LABELS[p], lines=1, elem_id=f"timeline-part-{p}") for p in sk.PART_NAMES]
        regenerate_button = gr.Button("Regenerate this segment (the others are kept)", elem_id="timeline-regenerate")

    @user_facing_errors("Split")
    def split(text):
        return split_rows(text)

    @user_facing_errors("Timeline")
    def make(table, style_text, seed_value):
        timeline = timeline_from_rows(table, style_text, seed_value)
        result = generate_timeline(pipeline, timeline)
        clip, files = export(workspace, result)
        return clip, summary_markdown(result), files, result

    @user_facing_errors("Regenerate")
    def regenerate(result, index, *texts):
        if result is None:
            raise InputError("make the timeline first")
        i = int(index or 1) - 1
        old = result.timeline._index(i)
        made = result.segments[old]
        edited = {p: t for p, t in zip(sk.PART_NAMES, texts) if t and t.strip() and t.strip() != made.texts[p]}
        segment = made.segment
        if edited:
            segment = Segment(content=segment.content, seconds=segment.seconds, style=segment.style,
                              parts={**(segment.parts or {}), **edited}, seed=segment.seed,
                              content_motion=segment.content_motion, style_motion=segment.style_motion)
            again = regenerate_segment(pipeline, result, old, segment=segment)
        else:   # nothing edited: another seed for that segment
            again = regenerate_segment(pipeline, result, old, seed=made.seed + 1)
        clip, files = export(workspace, again)
        return clip, summary_markdown(again), files, again

    split_button.click(split, sentence, rows, api_name="timeline_split")
    add_button.click(user_facing_errors("Add")(add_row), rows, rows, api_visibility="private")
    remove_button.click(user_facing_errors("Remove")(remove_row), [rows, row_index], rows, api_visibility="private")
    up_button.click(user_facing_errors("Move")(lambda t, i: move_row(t, i, -1)), [rows, row_index], rows,
                    api_visibility="private")
    down_button.click(user_facing_errors("Move")(lambda t, i: move_row(t, i, 1)), [rows, row_index], rows,
                      api_visibility="private")
    make_button.click(make, [rows, style, seed], [video, summary, downloads, state], api_name="timeline_make",
                      concurrency_limit=1)
    load_button.click(user_facing_errors("Texts")(segment_texts), [state, part_index], boxes, api_visibility="private")
    regenerate_button.click(regenerate, [state, part_index, *boxes], [video, summary, downloads, state],
                            api_name="timeline_regenerate", concurrency_limit=1)
    return {"sentence": sentence, "rows": rows, "style": style, "seed": seed, "summary": summary, "state": state}


def fill_from_session(session: dict | None, sentence: str | None = None) -> list:
    """After "Do it all": the panel's sentence, rows, style, seed, summary and result from the
    sequence the session just played (nothing changes after a one-action sentence)."""
    result = (session or {}).get("timeline")
    if result is None:
        return [gr.skip()] * 6
    timeline = result.timeline
    sentence = (sentence or "").strip() or ", then ".join(s.content for s in timeline.segments)
    rows = [[s.content, s.seconds, s.style or ""] for s in timeline.segments]
    return [sentence, rows, timeline.style or "", timeline.seed, summary_markdown(result), result]
