"""The SMooGPT browser app (Gradio): `build_demo(pipeline)` → gr.Blocks. Launched by app.py.

Gradio reads GRADIO_ANALYTICS_ENABLED when it is imported, so it is set here first.
"""

import os

os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")

from ui.layout import build_demo  # noqa: E402

__all__ = ["build_demo"]
