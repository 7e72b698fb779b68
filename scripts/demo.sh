#!/usr/bin/env bash
# Set up everything (system packages when root, venv, Python packages), then start the browser
# demo with the shipped checkpoints in assets/: open http://127.0.0.1:7860 (Ctrl+C stops it).
# Arguments go to app.py, e.g. `bash scripts/demo.sh --port 8080` or `--host 0.0.0.0`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export GRADIO_ANALYTICS_ENABLED=False HF_HUB_OFFLINE=1 TRANSFORMERS_OFFLINE=1
export NO_PROXY=${NO_PROXY:-127.0.0.1,localhost}
exec .venv/bin/python app.py "$@"
