"""The one format of a shipped model folder: `config.json` (format name, version, the
architecture config, the weights' dtype, and whatever the component records beside it —
e.g. the fingerprint of the part tokenizer it was trained on) next to `model.safetensors`.

    write_pretrained(folder, model.state_dict(), "smoogpt-diffusion-head", 1, config.to_dict(),
                     low_precision=param_names, extra={"tokenizer_fingerprint": ...})
    meta, state = read_pretrained(folder, "smoogpt-diffusion-head", 1)
    load_state(model, state)                      # cast back to the model's dtypes

Every component's save_pretrained/from_pretrained goes through here (the language model
keeps transformers' own T5 files and checks its header with `read_meta`), and every config
dataclass reads its dict with `config_from_dict`, so a foreign, older or truncated folder is
refused the same way everywhere. Written by hand: safetensors stores tensors only, and
huggingface_hub's mixin would add a hub-shaped config and download paths this offline
project never uses.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Iterable

import torch
from safetensors.torch import load_file, save_file

from smoogpt.errors import InputError

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"


def config_from_dict(cls, data: dict, what: str):
    """`cls(**data)` for a config dataclass; InputError naming unknown keys (a typo in a recipe
    or a folder from another version), and for a non-dict."""
    if not isinstance(data, dict):
        raise InputError(f"the {what} config must be a JSON object, got {type(data).__name__}")
    unknown = set(data) - {f.name for f in fields(cls)}
    if unknown:
        raise InputError(f"unknown {what} config keys: {sorted(unknown)}")
    return cls(**data)


def read_recipe(path: str | Path, what: str, sections: Iterable[str]) -> dict:
    """A training recipe (configs/*.json): the JSON object at `path` with no section outside
    `sections` (plus "description"); InputError when missing, invalid or unknown."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{what} recipe {path} does not exist")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise InputError(f"{what} recipe {path} is not valid JSON: {error}") from error
    if not isinstance(data, dict):
        raise InputError(f"{what} recipe {path} must be a JSON object")
    unknown = set(data) - set(sections) - {"description"}
    if unknown:
        raise InputError(f"{what} recipe {path} has unknown sections {sorted(unknown)}")
    return data


def check_header(meta: dict, path: Path, format_name: str, version: int) -> dict:
    """`meta` when it names `format_name` at `version`; InputError otherwise."""
    if meta.get("format") != format_name:
        raise InputError(f"{path} is not a {format_name} config (format {meta.get('format')!r})")
    if meta.get("version") != version:
        raise InputError(f"{path} has format version {meta.get('version')}, this code reads version {version}")
    return meta


def read_meta(path: Path, format_name: str, version: int, what: str) -> dict:
    """The checked JSON header at `path` (InputError when missing, unreadable or foreign)."""
    if not path.is_file():
        raise InputError(f"{path.parent} is not a saved {what} (no {path.name})")
    try:
        meta = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path} is not valid JSON: {error}") from None
    if not isinstance(meta, dict):
        raise InputError(f"{path} is not a {format_name} config")
    return check_header(meta, path, format_name, version)


def write_pretrained(directory: str | Path, state: dict[str, torch.Tensor], format_name: str, version: int,
                     config: dict, dtype: torch.dtype = torch.float16, low_precision: Iterable[str] | None = None,
                     extra: dict | None = None) -> Path:
    """Write config.json and model.safetensors into `directory` (created).

    Floating tensors named in `low_precision` (default: every floating tensor) are stored
    in `dtype`; the others (normalisers, EMA statistics, counters) as they are."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    low = None if low_precision is None else set(low_precision)
    out = {}
    for name, tensor in state.items():
        tensor = tensor.detach().cpu()
        if tensor.is_floating_point() and (low is None or name in low):
            tensor = tensor.to(dtype)
        out[name] = tensor.contiguous()
    save_file(out, str(directory / WEIGHTS_FILE))
    meta = {"format": format_name, "version": version, "config": config,
            "weights_dtype": str(dtype).replace("torch.", ""), **(extra or {})}
    (directory / CONFIG_FILE).write_text(json.dumps(meta, indent=2) + "\n")
    return directory


def read_pretrained(directory: str | Path, format_name: str, version: int, what: str | None = None
                    ) -> tuple[dict, dict[str, torch.Tensor]]:
    """(config.json contents, safetensors state) of a folder written by `write_pretrained`;
    InputError when it misses a file or holds another format or version."""
    directory = Path(directory)
    what = what or format_name
    if not (directory / CONFIG_FILE).is_file() or not (directory / WEIGHTS_FILE).is_file():
        raise InputError(f"{directory} is not a saved {what} (needs {CONFIG_FILE} and {WEIGHTS_FILE})")
    meta = read_meta(directory / CONFIG_FILE, format_name, version, what)
    return meta, load_file(str(directory / WEIGHTS_FILE))


def load_state(model: torch.nn.Module, state: dict[str, torch.Tensor]) -> None:
    """Load a saved state into `model` (strict), each tensor cast to the dtype the model uses."""
    reference = model.state_dict()
    model.load_state_dict({k: v.to(reference[k].dtype) if k in reference else v for k, v in state.items()},
                          strict=True)
