"""Reading agent checkpoints safely: ``torch.load(weights_only=True)``, then the checkpoint's kind is checked.

Training writes a ``prodrive`` entry into every Lightning checkpoint (:func:`checkpoint_meta`): the format version,
the agent and its preset. :func:`read_checkpoint` refuses, with one line naming the file, anything that is not such
a checkpoint: a file torch will not load without running code (a pickled ``os.system``, say: nothing is executed),
a non-checkpoint file, a checkpoint of another agent or preset, or a newer format. Checkpoints written before the
``prodrive`` entry existed are recognised by their saved experiment config.
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path

from prodrive.errors import DataFormatError

CHECKPOINT_FORMAT = 1


def checkpoint_meta(agent: str, preset: str) -> dict:
    """The ``prodrive`` entry training stores in a checkpoint."""
    return {"format": CHECKPOINT_FORMAT, "agent": agent, "preset": preset}


def _meta(ck: dict) -> dict | None:
    if isinstance(ck.get("prodrive"), dict):
        return ck["prodrive"]
    hp = ck.get("hyper_parameters")
    config = hp.get("config") if isinstance(hp, dict) else None
    if isinstance(config, dict) and isinstance(config.get("model"), dict):  # before the entry existed
        return {"format": 0, "agent": config["model"].get("agent"), "preset": config["model"].get("preset")}
    if isinstance(hp, dict) and "hidden_dim" in hp:  # an EgoStatusMLP checkpoint from before the entry
        return {"format": 0, "agent": "ego_status_mlp", "preset": None}
    return None


def read_checkpoint(path: str | Path, agent: str, preset: str | None = None) -> dict:
    """The checkpoint dict of ``agent`` (and ``preset``, if given) at ``path``.

    Raises:
        FileNotFoundError: no such file.
        DataFormatError: the file is not a loadable prodrive checkpoint of that kind (the message names the file).
    """
    import torch

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as e:  # weights_only refused a global (nothing was run), or not a pickle at all
        msg = str(e)
        m = re.search(r"Unsupported global: GLOBAL ([\w.]+)", msg) or re.search(
            r"WeightsUnpickler error: ([^\n]+)", msg
        )
        reason = m.group(1) if m else msg.strip().splitlines()[0][:120] if msg.strip() else type(e).__name__
        if "Unsupported global" in msg:
            raise DataFormatError(
                f"{path}: refused, it asks for {reason} (not a plain weights checkpoint; nothing was run)"
            ) from None
        raise DataFormatError(f"{path}: not a readable checkpoint ({reason})") from None
    except Exception as e:  # not a torch file, truncated, ...
        raise DataFormatError(
            f"{path}: not a readable checkpoint ({type(e).__name__}: {str(e).splitlines()[0][:160] if str(e) else ''})"
        ) from None
    if not isinstance(ck, dict) or not isinstance(ck.get("state_dict"), dict):
        raise DataFormatError(f"{path}: not a prodrive training checkpoint (no state_dict)")
    meta = _meta(ck)
    if meta is None:
        raise DataFormatError(f"{path}: not a prodrive training checkpoint (no prodrive metadata or experiment config)")
    if int(meta.get("format", 0)) > CHECKPOINT_FORMAT:
        raise DataFormatError(
            f"{path}: checkpoint format {meta['format']} is newer than this prodrive reads ({CHECKPOINT_FORMAT})"
        )
    if meta.get("agent") != agent:
        raise DataFormatError(f"{path}: a {meta.get('agent')} checkpoint, not {agent}")
    if preset is not None and meta.get("preset") not in (None, preset):
        raise DataFormatError(f"{path}: a {agent} checkpoint of preset {meta['preset']}, not {preset}")
    return ck
