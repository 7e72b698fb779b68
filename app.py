"""The SMooGPT browser demo.

    python app.py                          # http://127.0.0.1:7860, shipped checkpoints in assets/
    python app.py --host 0.0.0.0 --port 8080 --assets DIR --queue-size 16

The model is loaded once per process and shared by every request (nothing in it is changed
by a request). Runs offline: no telemetry, no share link, nothing fetched from a CDN.
`demo` is built on first access (so `gradio app.py` finds it) from the checkpoints in
$SMOOGPT_ASSETS or assets/.
"""

from __future__ import annotations

import os

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
# Gradio's start-up self-check requests the local server; through a proxy it fails (403).
os.environ.setdefault("NO_PROXY", "127.0.0.1,localhost")
os.environ.setdefault("no_proxy", os.environ["NO_PROXY"])
# Requests run in several threads on two cores: numpy's BLAS threads would only oversubscribe them
# (a 4×4 inverse in the renderer took milliseconds under load). Set before numpy is imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import logging  # noqa: E402
from pathlib import Path  # noqa: E402

from smoogpt.paths import ASSETS_DIR  # noqa: E402
from ui import build_demo  # noqa: E402

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 7860
DEFAULT_QUEUE_SIZE = 16
CONCURRENCY = 2               # two cores: more parallel requests only queue inside torch
MAX_UPLOAD = "21mb"           # the motion loader caps files at 20 MB; Gradio refuses bigger uploads first
# A session keeps its uploaded motions (up to a few MB) in memory; the oldest go beyond this.
STATE_SESSIONS = 500
DEFAULT_ASSETS = ASSETS_DIR

log = logging.getLogger("smoogpt.app")


def create_demo(assets: str | Path | None = None, queue_size: int = DEFAULT_QUEUE_SIZE):
    """Load the shipped models from `assets` and build the queued app."""
    from smoogpt.pipeline import SMooGPT

    assets = Path(assets or os.environ.get("SMOOGPT_ASSETS") or DEFAULT_ASSETS)
    log.info("loading SMooGPT from %s", assets)
    pipeline = SMooGPT.from_pretrained(assets)
    return build_demo(pipeline).queue(max_size=queue_size, default_concurrency_limit=CONCURRENCY)


def launch(demo, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, **kwargs):
    """Start the server (share link off, API page on)."""
    return demo.launch(server_name=host, server_port=port, share=False, max_file_size=MAX_UPLOAD,
                       footer_links=["api"], show_error=False, state_session_capacity=STATE_SESSIONS, **kwargs)


_demo = None


def __getattr__(name: str):
    global _demo
    if name == "demo":
        if _demo is None:
            _demo = create_demo()
        return _demo
    raise AttributeError(name)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="SMooGPT browser demo (Gradio)")
    parser.add_argument("--host", default=DEFAULT_HOST, help="address to bind (default 127.0.0.1: this machine only)")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT)
    parser.add_argument("--assets", default=None, help="folder with lm/, tokenizer/ (and diffusion/); default assets/")
    parser.add_argument("--queue-size", type=int, default=DEFAULT_QUEUE_SIZE,
                        help="requests waiting beyond this are refused with 'queue full'")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.queue_size < 1:
        parser.error("--queue-size must be at least 1")
    try:
        demo = create_demo(args.assets, args.queue_size)
    except FileNotFoundError as error:
        parser.exit(2, f"error: {error}\n")
    launch(demo, args.host, args.port)


if __name__ == "__main__":
    main()
