"""The page: inputs and "Do it all" with the result beside them, the examples gallery, then
Step 1 (reason), Step 2 (compose, with keep toggles) and Step 3 (generate / regenerate).

    demo = build_demo(SMooGPT.from_pretrained())
    demo.queue(max_size=16).launch(server_name="127.0.0.1")

API endpoints (gradio_client), named after the buttons: /reason, /compose, /generate,
/regenerate, /do_it_all, and /stylize (inputs of /do_it_all, returns just the video, the
BVH and the texts JSON). docs/app.md lists their parameters.
"""

from __future__ import annotations

import gradio as gr

from smoogpt import skeleton as sk
from smoogpt.errors import InputError
from smoogpt.pipeline import DEFAULT_STYLE_GUIDANCE, GENERATE_TEMPERATURE, MAX_SECONDS, MIN_SECONDS
from ui.examples import EXAMPLES_DIR, gallery
from ui.footer import FOOTER_MARKDOWN
from ui.handlers import (CONTENT_FROM, MAX_STYLE_AMOUNT, MAX_STYLE_STRENGTH, MAX_TEMPERATURE, MAX_VARIATIONS, MIN_STYLE_STRENGTH,
                         MIN_TEMPERATURE, PARTS, SOURCE_INPUTS_A_MODE_SKIPS, STYLE_FROM, AppHandlers,
                         format_timings, named_inputs, new_session, parts_from_values, user_facing_errors, describe_reasoning)
from ui.viewer import viewer_component
from ui.timeline import fill_from_session, play_sequence, sequence_of, timeline_panel, with_sequence_note
from ui.workspace import Workspace

DEFAULT_SECONDS = 4.0
DEFAULT_TEMPERATURE = GENERATE_TEMPERATURE
DELETE_CACHE = (600, 1800)   # Gradio's copies of result files: checked every 10 min, removed after 30
DEFINITION_CHARS = 70
SESSION_TTL_S = 2 * 3600     # a session's uploaded motions and tokens are dropped after this
# The events that generate and render share one queue of MOTION_CONCURRENCY running requests:
# the generation inside is limited to two at a time (handlers.GENERATION_SLOTS) and videos render
# one at a time on the render thread, so a request waiting only for its motion is not held
# behind other requests' videos; beyond this, requests wait in Gradio's queue (position shown).
EXAMPLE_PREVIEW_NOTE = ("*The example's motion plays in the viewer above; press ▶ Do it all for its texts, "
                        "video and downloads.*")
MOTION_CONCURRENCY = 4
MOTION_QUEUE = {"concurrency_limit": MOTION_CONCURRENCY, "concurrency_id": "motion"}

INTRO = f"""
# SMooGPT — stylized motion through body-part text
Say **what** the body should do (content) and **how** (style); SMooGPT writes one short text per body
part, merges content and style part by part, and turns the texts into a skeleton motion.
**New here?** Click an example below, then press **▶ Do it all**. Later, edit any body-part text in
Step 2 and press **Regenerate edited parts only**: the other parts keep their motion exactly.
"""

STYLE_STRENGTH_ON = ("Scales the style adapter's guidance towards the uploaded **style motion**: 0 ignores it, 1 is the "
                     "trained setting, higher pushes harder. Used only when the style comes from a motion file. "
                     "Default 0: measured on the test takes, the shipped adapter does not yet make the style more "
                     "recognisable and adds foot sliding (docs/diffusion.md); the style motion still steers through "
                     "its part texts (Step 1).")
STYLE_STRENGTH_NO_ADAPTER = ("**Style strength has no effect here:** the shipped diffusion head (`assets/diffusion`) has "
                             "no style adapter, so the control is disabled. A style motion still works: it is read "
                             "into style part texts in Step 1.")
STYLE_STRENGTH_OFF = ("**Style strength has no effect here:** the style adapter (`assets/diffusion`) is not shipped, "
                      "so motions come straight from the language model's tokens and the control is disabled. "
                      "A style motion still works: it is read into style part texts in Step 1.")


def _lexicon_choices(pipeline) -> list[tuple[str, str]]:
    choices = []
    for entry in pipeline.style_lexicon:
        definition = entry.definition if len(entry.definition) <= DEFINITION_CHARS else \
            entry.definition[:DEFINITION_CHARS - 1].rstrip() + "…"
        choices.append((f"{entry.name} — {definition}", entry.name))
    return sorted(choices, key=lambda c: c[0].lower())


def _scaled(progress, low: float, high: float):
    """A progress callback for one stage of a multi-stage handler."""
    return lambda fraction, desc=None: progress(low + (high - low) * fraction, desc=desc)


def build_demo(pipeline, examples_dir=EXAMPLES_DIR, workspace: Workspace | None = None) -> gr.Blocks:
    """The Gradio app around a loaded SMooGPT pipeline (the model is shared, never changed)."""
    handlers = AppHandlers(pipeline, workspace)
    adapter = handlers.has_style_adapter
    strength_note = (STYLE_STRENGTH_ON if adapter else STYLE_STRENGTH_NO_ADAPTER if handlers.has_diffusion
                     else STYLE_STRENGTH_OFF)
    labels = sk.PART_LABELS

    with gr.Blocks(title="SMooGPT — stylized motion", analytics_enabled=False, delete_cache=DELETE_CACHE) as demo:
        session = gr.State(new_session, time_to_live=SESSION_TTL_S)
        gr.Markdown(INTRO, elem_id="intro")
        with gr.Row(equal_height=False):
            with gr.Column(scale=5):
                with gr.Group():
                    content_from = gr.Radio(list(CONTENT_FROM), value="text", label="Content from", elem_id="content-from")
                    content_text = gr.Textbox(label="Content — what the body does", placeholder="a person walks forward",
                                              max_lines=3, elem_id="content-text")
                    nearest_pick = gr.Radio([], value=None, visible=False, elem_id="nearest-contents",
                                            label="Not a known content: the motion stands calmly. Pick one of the "
                                                  "nearest known contents to use it instead")
                    content_motion = gr.File(label="Content motion: BVH, or .npy of features or (T, 22, 3) joints "
                                             "(≤ 20 MB, ≤ 60 s)", type="filepath", visible=False,
                                             elem_id="content-motion")
                with gr.Group():
                    style_from = gr.Radio(list(STYLE_FROM), value="text", label="Style from", elem_id="style-from")
                    style_pick = gr.Dropdown(_lexicon_choices(pipeline), value=None, filterable=True,
                                             label=f"Pick one of the {len(pipeline.style_lexicon)} named styles "
                                                   f"(type to search; fills the style text)", elem_id="style-pick")
                    style_text = gr.Textbox(label="Style — how it is done (a named style or any description)",
                                            placeholder="old · like a zombie · as if drunk · like a tired robot",
                                            max_lines=3, elem_id="style-text")
                    style_motion = gr.File(label="Style motion: BVH, or .npy of features or (T, 22, 3) joints "
                                           "(≤ 20 MB, ≤ 60 s)", type="filepath", visible=False, elem_id="style-motion")
                with gr.Row():
                    seconds = gr.Slider(MIN_SECONDS, MAX_SECONDS, value=DEFAULT_SECONDS, step=0.5,
                                        label="Length (seconds)", elem_id="seconds")
                    seed = gr.Number(value=0, precision=0, minimum=0, label="Seed",
                                     info="matters when temperature > 0", elem_id="seed")
                with gr.Accordion("Sampling, variations and style strength", open=False, elem_id="settings"):
                    temperature = gr.Slider(MIN_TEMPERATURE, MAX_TEMPERATURE, value=DEFAULT_TEMPERATURE, step=0.05,
                                            label="Temperature", elem_id="temperature",
                                            info="0 = greedy (tends to freeze the body); default 0.8 samples, reproducibly per seed")
                    variations = gr.Slider(1, MAX_VARIATIONS, value=1, step=1, label="Variations", elem_id="variations",
                                           info="N results for the same texts, seeds seed … seed+N−1, side by side")
                    style_strength = gr.Slider(MIN_STYLE_STRENGTH, MAX_STYLE_STRENGTH, value=DEFAULT_STYLE_GUIDANCE, step=0.1,
                                               label="Style strength (style adapter guidance)", interactive=adapter,
                                               elem_id="style-strength")
                    gr.Markdown(strength_note, elem_id="style-strength-note")
                    style_amount = gr.Slider(0.0, MAX_STYLE_AMOUNT, value=1.0, step=0.1, label="Style amount",
                                             elem_id="style-amount",
                                             info="0 = the content alone, 1 = the style as described, up to 1.5 = "
                                                  "exaggerated (the style's retrieval weight and constraint targets)")
                    generator = gr.Radio(list(handlers.generators), value=handlers.default_generator,
                                         label="Generator", elem_id="generator",
                                         info="retrieval: real part motion from the memory of recorded takes, chosen "
                                              "by the part texts (default); lm: the language model (reads posture "
                                              "texts, ignores most others); rag, listed only with a model trained "
                                              "for it: the language model edits what retrieval found (docs/lm.md)")
                do_all = gr.Button("▶ Do it all  (reason → compose → generate)", variant="primary", size="lg",
                                   elem_id="do-it-all")
                example_inputs = [content_from, content_text, content_motion, style_from, style_text, style_motion,
                                  seconds, seed]
                rows = gallery(examples_dir)
                examples = gr.Examples([r.row() for r in rows], inputs=example_inputs,
                                       example_labels=[r.label for r in rows],
                                       label="Examples — click one to see it in the viewer and fill the inputs "
                                             "above, then press ▶ Do it all",
                                       examples_per_page=len(rows), elem_id="examples", api_visibility="private")

            with gr.Column(scale=6):
                viewer = viewer_component()
                video = gr.Video(label="Result", interactive=False, autoplay=True, loop=True,
                                 elem_id="result-video")
                timings = gr.Markdown(label="timings", elem_id="timings")
                texts_used = gr.Markdown("*Your motion appears here — pick an example on the left and press ▶ Do it all.*",
                                         label="texts used", elem_id="texts-used")
                filmstrip = gr.Image(label="Filmstrip", type="filepath", interactive=False, elem_id="filmstrip")
                downloads = gr.File(label="Downloads", file_count="multiple", interactive=False, elem_id="downloads")
                gr.Markdown(f"Downloads: the video (MP4), the motion as BVH (opens in Blender), its "
                            f"{sk.FEATURE_DIM}-d HumanML3D features and ({sk.NUM_JOINTS}, 3) joints as .npy, and "
                            f"every text, seed and token as JSON.", elem_id="downloads-note")

        with gr.Row():
            gr.Markdown("## Step 1 · Reason\nEach input becomes six body-part texts. Edit any of them before "
                        "composing.")
            reason_button = gr.Button("1 · Reason", elem_id="reason")
        grounding = gr.Markdown(label="grounding", elem_id="grounding")
        content_global = gr.Textbox(label="Content — global sentence (what the content was understood as)",
                                    interactive=False, elem_id="content-global")
        with gr.Row():
            with gr.Column():
                gr.Markdown("**Content part texts**")
                content_boxes = [gr.Textbox(label=labels[p], lines=2, elem_id=f"content-{p}") for p in PARTS]
            with gr.Column():
                gr.Markdown("**Style part texts**")
                style_boxes = [gr.Textbox(label=labels[p], lines=2, elem_id=f"style-{p}") for p in PARTS]

        with gr.Row():
            gr.Markdown("## Step 2 · Compose\nContent and style merged part by part. Edit or paste your own texts; "
                        "a ticked **keep** leaves that text as it is when you press Compose again.")
            compose_button = gr.Button("2 · Compose", elem_id="compose")
        composed_boxes, keep_boxes = [], []
        for p in PARTS:
            with gr.Row(equal_height=True):
                composed_boxes.append(gr.Textbox(label=labels[p], lines=2, scale=9, elem_id=f"composed-{p}"))
                keep_boxes.append(gr.Checkbox(label="keep", value=False, scale=1, min_width=80, elem_id=f"keep-{p}"))
        gr.Markdown("## Step 3 · Generate\n**Generate** makes a new motion from the six texts above. **Regenerate "
                    "edited parts only** makes again just the parts whose text you changed since the last result; "
                    "the other parts keep exactly the same motion. The result appears at the top of the page.")
        with gr.Row():
            generate_button = gr.Button("3 · Generate", variant="primary", elem_id="generate")
            regenerate_button = gr.Button("Regenerate edited parts only", elem_id="regenerate")
        with gr.Accordion("Timeline · several actions in a row, up to 60 s", open=False, elem_id="timeline-panel"):
            panel = timeline_panel(pipeline, handlers.workspace)
        gr.Markdown(FOOTER_MARKDOWN, elem_id="footer")

        # API-only endpoint: the whole chain with a compact answer (hidden outputs).
        stylize_button = gr.Button(visible=False)
        api_video = gr.Video(visible=False)
        api_bvh = gr.File(visible=False)
        api_texts = gr.JSON(visible=False)

        # --- events --------------------------------------------------------------------------
        # Showing and hiding inputs never waits behind a generation: no concurrency limit.
        content_from.change(lambda source: (gr.update(visible=source == "text"), gr.update(visible=source != "text")),
                            content_from, [content_text, content_motion], api_visibility="private",
                            concurrency_limit=None)
        style_from.change(lambda source: (gr.update(visible=source == "text"), gr.update(visible=source == "text"),
                                          gr.update(visible=source != "text")),
                          style_from, [style_pick, style_text, style_motion], api_visibility="private",
                          concurrency_limit=None)
        style_pick.change(lambda name: (gr.update(value=name), gr.update(value="text")) if name else
                          (gr.update(), gr.update()), style_pick, [style_text, style_from], api_visibility="private",
                          concurrency_limit=None)

        part_names = list(PARTS)
        source_names = ["content_from", "content_text", "content_motion", "style_from", "style_text", "style_motion"]

        def reason_outputs(content, style):
            return [content["global"] or "", *[content["parts"][p] for p in PARTS],
                    *[style["parts"][p] for p in PARTS], describe_reasoning(content, style)]

        @user_facing_errors("Reason")
        def reason_event(*values):
            (*sources, seed_value, state, progress) = values
            content, style, spent = handlers.reason(state, *sources, seed_value, progress=progress)
            return [*reason_outputs(content, style), format_timings(spent), state]

        @user_facing_errors("Compose")
        def compose_event(*values):
            *texts, seed_value, state, progress = values
            n = len(PARTS)
            content, style, current = (parts_from_values(texts[i * n:(i + 1) * n], what) for i, what in
                                       enumerate(("content part texts", "style part texts", "composed part texts")))
            keep = {p: bool(v) for p, v in zip(PARTS, texts[3 * n:4 * n])}
            composed, spent = handlers.compose(state, content, style, current, keep, seed_value, progress=progress)
            return [*[composed[p] for p in PARTS], format_timings(spent), state]

        def result_outputs(outputs, state):
            return [outputs.video, outputs.filmstrip, outputs.files, outputs.texts_markdown,
                    format_timings(outputs.timings), outputs.viewer, state]

        def viewer_first(draft):
            """Only the viewer's new motion: the page has one component to update before it plays."""
            return [gr.skip()] * (len(result_components) - 2) + [draft.viewer, gr.skip()]

        def draft_outputs(draft, state):
            """The motion in the viewer at once; the last result's video and files cleared until
            the new ones are rendered."""
            return [None, None, None, draft.texts_markdown, format_timings(draft.timings), draft.viewer, state]

        @user_facing_errors("Generate")
        def generate_event(*values):
            *texts, seconds_value, seed_value, temperature_value, variations_value, strength, generator_value, amount, \
                state, progress = values
            draft = handlers.generate(state, parts_from_values(texts, "composed part texts"), seconds_value,
                                      seed_value, temperature_value, variations_value, strength,
                                      generator=generator_value, progress=progress, render=False, style_amount=amount)
            yield viewer_first(draft)
            yield draft_outputs(draft, state)
            yield result_outputs(draft.publish(progress), state)

        @user_facing_errors("Regenerate")
        def regenerate_event(*values):
            *texts, temperature_value, strength, generator_value, amount, state, progress = values
            draft = handlers.regenerate(state, parts_from_values(texts, "composed part texts"), temperature_value,
                                        strength, generator=generator_value, progress=progress, render=False,
                                        style_amount=amount)
            yield viewer_first(draft)
            yield draft_outputs(draft, state)
            yield result_outputs(draft.publish(progress), state)

        def run_all(values, keep_going_after_reason: bool = False, render: bool = True):
            """Reason → compose → generate. With keep_going_after_reason, a later step's input
            error becomes a warning and (content, style, None, None) is returned, so the page
            still shows Step 1's texts to edit. With render=False the last item is a Draft."""
            *sources, seconds_value, seed_value, temperature_value, variations_value, strength, generator_value, amount, \
                state, progress = values
            content, style, spent = handlers.reason(state, *sources, seed_value, progress=_scaled(progress, 0, 0.3))
            state.pop("timeline", None)
            pieces = sequence_of(content)
            try:
                composed, compose_spent = handlers.compose(state, content["parts"], style["parts"], seed=seed_value,
                                                           progress=_scaled(progress, 0.3, 0.5))
                if pieces:   # several actions in sequence: played as a timeline (ui/timeline.py)
                    outputs = play_sequence(handlers, state, pieces, sources[3], sources[4], seconds_value, seed_value,
                                            temperature_value, strength, generator_value, amount,
                                            progress=_scaled(progress, 0.5, 1.0), render=render)
                    content = with_sequence_note(content, pieces)
                else:
                    outputs = handlers.generate(state, composed, seconds_value, seed_value, temperature_value,
                                                variations_value, strength, generator=generator_value,
                                                progress=_scaled(progress, 0.5, 1.0), render=render,
                                                style_amount=amount)
            except InputError as error:
                if not keep_going_after_reason:
                    raise
                gr.Warning(f"Do it all stopped after Step 1: {error}")
                return content, style, None, None
            outputs.timings = {**spent, **compose_spent, **outputs.timings}
            return content, style, composed, outputs

        @user_facing_errors("Do it all")
        def do_it_all_event(*values):
            content, style, composed, draft = run_all(values, keep_going_after_reason=True, render=False)
            state = values[-2]
            if draft is None:
                unchanged = [gr.update()] * (2 * len(PARTS) + len(result_components) - 1)
                yield [*reason_outputs(content, style), *unchanged, state]
                return
            steps = [*reason_outputs(content, style), *[composed[p] for p in PARTS], *[False] * len(PARTS)]
            # The viewer's motion alone first (the page updates one component), then the texts;
            # the viewer plays while the video renders.
            yield [*[gr.skip()] * len(steps), *viewer_first(draft)]
            yield [*steps, *draft_outputs(draft, state)]
            yield [*steps, *result_outputs(draft.publish(values[-1]), state)]

        @user_facing_errors("Stylize")
        def stylize_event(*values):
            *rest, progress = values
            _, _, _, outputs = run_all([*rest, new_session(), progress])
            bvh = next(f for f in outputs.files if f.endswith(".bvh"))
            return outputs.video, bvh, outputs.texts_json

        settings_names = ["seconds", "seed", "temperature", "variations", "style_strength", "generator", "style_amount"]
        settings = [seconds, seed, temperature, variations, style_strength, generator, style_amount]
        result_components = [video, filmstrip, downloads, texts_used, timings, viewer, session]
        reason_components = [content_global, *content_boxes, *style_boxes, grounding]
        sources = [content_from, content_text, content_motion, style_from, style_text, style_motion]

        reason_event_handle = reason_button.click(
            named_inputs(reason_event, [*source_names, "seed", "session"], optional=SOURCE_INPUTS_A_MODE_SKIPS),
            [*sources, seed, session], [*reason_components, timings, session], api_name="reason",
            show_progress_on=[grounding])
        compose_button.click(
            named_inputs(compose_event, [f"content_{p}" for p in part_names] + [f"style_{p}" for p in part_names]
                         + [f"composed_{p}" for p in part_names] + [f"keep_{p}" for p in part_names]
                         + ["seed", "session"],
                         optional=tuple(f"composed_{p}" for p in part_names)),   # read only where kept
            [*content_boxes, *style_boxes, *composed_boxes, *keep_boxes, seed, session],
            [*composed_boxes, timings, session], api_name="compose", show_progress_on=composed_boxes)
        generate_button.click(
            named_inputs(generate_event, [f"composed_{p}" for p in part_names] + settings_names + ["session"]),
            [*composed_boxes, *settings, session], result_components, api_name="generate", show_progress_on=[video],
            scroll_to_output=True, **MOTION_QUEUE)
        regenerate_button.click(
            named_inputs(regenerate_event, [f"composed_{p}" for p in part_names]
                         + ["temperature", "style_strength", "generator", "style_amount", "session"]),
            [*composed_boxes, temperature, style_strength, generator, style_amount, session], result_components,
            api_name="regenerate",
            show_progress_on=[video], scroll_to_output=True, **MOTION_QUEUE)
        do_all_event_handle = do_all.click(
            named_inputs(do_it_all_event, [*source_names, *settings_names, "session"],
                         optional=SOURCE_INPUTS_A_MODE_SKIPS),
            [*sources, *settings, session],
            [*reason_components, *composed_boxes, *keep_boxes, *result_components], api_name="do_it_all",
            show_progress_on=[video], **MOTION_QUEUE)
        # A gallery example opens in the viewer at once (its motion computed when the app started;
        # one not ready yet is generated inside the generation slots).
        @user_facing_errors("Example")
        def example_preview(*values):
            *row, _progress = values
            return handlers.example_viewer(*row), EXAMPLE_PREVIEW_NOTE

        examples.load_input_event.then(named_inputs(example_preview, [c.elem_id.replace("-", "_") for c in example_inputs]),
                                       example_inputs, [viewer, texts_used], api_visibility="private",
                                       show_progress="hidden", concurrency_limit=None)   # a cache look-up
        handlers.preview_examples([r.row() for r in rows])

        # An unknown content: its nearest known contents, one click away (they fill the content text).
        def nearest_contents(state):
            understanding = ((state or {}).get("content") or {}).get("understanding") or {}
            if understanding.get("known", True) or understanding.get("method") != "idle":
                return gr.update(choices=[], value=None, visible=False)
            names = [name for name, _ in understanding.get("nearest") or []]
            return gr.update(choices=names, value=None, visible=bool(names))

        for event in (reason_event_handle, do_all_event_handle):
            event.then(nearest_contents, session, nearest_pick, api_visibility="private", concurrency_limit=None)
        # A sentence played as a timeline fills the Timeline panel with its segments, to edit there.
        do_all_event_handle.then(fill_from_session, [session, content_text],
                                 [panel[k] for k in ("sentence", "rows", "style", "seed", "summary", "state")],
                                 api_visibility="private", concurrency_limit=None)
        nearest_pick.change(lambda name: (gr.update(value=name) if name else gr.update()), nearest_pick, content_text,
                            api_visibility="private", concurrency_limit=None)
        stylize_button.click(
            named_inputs(stylize_event, [*source_names, *settings_names], optional=SOURCE_INPUTS_A_MODE_SKIPS),
            [*sources, *settings], [api_video, api_bvh, api_texts], api_name="stylize", **MOTION_QUEUE)
    return demo
