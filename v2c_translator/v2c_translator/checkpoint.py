"""Resumable training: a run's whole state saved after every epoch, checked on resume against
what the run depends on (``v2c-train --resume``, ``v2c-hand-tune --resume``)."""

from __future__ import annotations

from pathlib import Path

import torch

FORMAT = "v2c-checkpoint/1"


def save(path: Path, key: dict, **state: object) -> None:
    """Write a training state to ``path`` atomically (a run killed while saving keeps the
    previous one). ``key``: what the run depends on (nested dicts, lists, numbers, strings);
    ``state``: tensors, state dicts and plain values (``torch.load(weights_only=True)`` reads them)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save({"format": FORMAT, "key": key, **state}, tmp)
    tmp.replace(path)


def load(path: Path, key: dict, partial: bool = False) -> dict:
    """The state saved in ``path`` by :func:`save`, checked against the resuming run's ``key``.

    Args:
        partial: compare only the entries ``key`` has (to refuse a wrong resume early, before
            the slow part of a run's set-up computes the rest of its key).

    Raises:
        ValueError: not a readable checkpoint, or saved by a run whose key differs (the message
            names the entries that differ, e.g. ``train.lr``).
    """
    try:
        state = torch.load(path, weights_only=True)
    except Exception as e:  # torch raises pickle, zip and runtime errors alike for a damaged file
        raise ValueError(f"{path}: not a readable checkpoint ({str(e).splitlines()[0][:200]})") from e
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} file")
    saved = {k: v for k, v in state["key"].items() if k in key} if partial else state["key"]
    differ = differences(saved, key)
    if differ:
        raise ValueError(f"{path} was saved by another run: it differs in {', '.join(differ)}")
    return state


def differences(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The dotted keys whose values differ between two nested dicts, sorted."""
    out: list[str] = []
    for k in sorted(a.keys() | b.keys()):
        x, y = a.get(k), b.get(k)
        if isinstance(x, dict) and isinstance(y, dict):
            out += differences(x, y, f"{prefix}{k}.")
        elif x != y:
            out.append(f"{prefix}{k}")
    return out


def refuse_leftover(path: Path, resume: bool, flag: str = "--resume") -> None:
    """Raise if ``path`` holds an unfinished run and the caller did not ask to resume it: a new
    run must not overwrite hours of training silently.

    Raises:
        ValueError: naming ``flag``.
    """
    if path.is_file() and not resume:
        raise ValueError(f"{path} holds an unfinished run: pass {flag} to go on with it, or remove it")
