"""DROW checkpoints: the weights with everything needed to use them, as plain data.

A checkpoint is a dict ``{"format_version", "classes", "config", "state_dict"}`` saved with
`torch.save`; ``config`` is the full `DetectorConfig` as plain data (cutout, network, labels,
voting, inference). It loads with ``torch.load(weights_only=True)`` onto the CPU, whatever device
it was saved from. `torch.save` writes a zip archive whose records carry CRC-32 checksums;
`torch.load` does not check them (a flipped byte in the weights loads as a wrong weight), so
`load_checkpoint` checks them first.
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import torch
from torch import nn

from drow_detect.config import DetectorConfig
from drow_detect.outputs import atomic_output
from drow_detect.yaml_config import ConfigError, config_from_mapping

FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file is malformed, of another format version, or for another class set."""


def save_checkpoint(path: str | Path, model: nn.Module, config: DetectorConfig) -> Path:
    """Write `model`'s weights (moved to CPU) with `config` to `path`; returns the path."""
    path = Path(path)
    state = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    crc = torch.serialization.get_crc32_options()
    # the checksums load_checkpoint checks; torch's option is process-wide, so a save in
    # another thread meanwhile also writes them (harmless), and the caller's option comes back
    torch.serialization.set_crc32_options(True)
    try:
        with atomic_output(path, mode="wb") as fp:  # an interrupted save leaves the old file
            torch.save({
                "format_version": FORMAT_VERSION,
                "classes": list(config.classes),
                "config": config.model_dump(mode="json"),
                "state_dict": state,
            }, fp)
    finally:
        torch.serialization.set_crc32_options(crc)
    return path


def _check_record_checksums(path: Path) -> None:
    """Refuse a checkpoint archive any of whose records fails its stored CRC-32 (a damaged
    copy). An archive saved with torch's checksums off stores 0 for each: nothing to check."""
    if not zipfile.is_zipfile(path):
        return  # not an archive: torch.load says so below
    try:
        with zipfile.ZipFile(path) as archive:
            if not any(info.CRC for info in archive.infolist()):
                return
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, NotImplementedError):
        return  # unreadable as a zip: torch.load's refusal names the file below
    if bad is not None:
        raise CheckpointError(f"{path}: corrupt: record '{bad}' does not match its stored "
                              f"CRC-32 checksum (a damaged copy); replace the file")


def load_checkpoint(path: str | Path, classes: Sequence[str] | None = None
                    ) -> tuple[dict[str, torch.Tensor], DetectorConfig]:
    """(state_dict on CPU, config) of a checkpoint; refuses another format or class set.

    `classes`, if given, must equal the checkpoint's classes in order.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no DROW checkpoint at {path}")
    _check_record_checksums(path)
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # pickle/zip errors come in many types
        # torch's own text (advice on weights_only, a stray KeyError) says nothing about the file
        raise CheckpointError(f"{path}: not a DROW checkpoint (torch.load cannot read it as "
                              f"a weights-only checkpoint: {type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise CheckpointError(f"{path}: a DROW checkpoint is a dict, got {type(data).__name__}")
    missing = [k for k in ("format_version", "classes", "config", "state_dict") if k not in data]
    if missing:
        raise CheckpointError(f"{path}: not a DROW checkpoint, missing key(s) {missing}")
    if data["format_version"] != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format_version {data['format_version']!r}, "
                              f"this code reads version {FORMAT_VERSION}")
    stored = [str(c) for c in data["classes"]]
    if classes is not None and list(classes) != stored:
        raise CheckpointError(f"{path}: checkpoint is for classes {stored}, "
                              f"but classes {list(classes)} were asked for")
    try:
        config = config_from_mapping(DetectorConfig, data["config"], f"{path} [config]")
    except ConfigError as exc:
        raise CheckpointError(str(exc)) from None
    if list(config.classes) != stored:
        raise CheckpointError(f"{path}: 'classes' {stored} disagrees with its config's "
                              f"classes {list(config.classes)}")
    state = data["state_dict"]
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: 'state_dict' is a {type(state).__name__}, not a dict "
                              f"of tensors")
    for name, value in state.items():
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(f"{path}: state_dict entry {name!r} is a "
                                  f"{type(value).__name__}, not a tensor")
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise CheckpointError(f"{path}: state_dict entry {name!r} holds "
                                  f"{int((~torch.isfinite(value)).sum())} non-finite values: "
                                  f"the weights are corrupt")
    return dict(state), config
