"""Learning-rate schedules shared by the trainers (``v2c-train``, ``v2c-hand-tune``)."""

from __future__ import annotations

import math

import torch

LR_SCHEDULES = ("constant", "cosine")
"""``constant``: the configured rate throughout; ``cosine``: it falls along a half cosine, step by
step, from the configured rate to zero at the last step of the epoch budget."""


def lr_factor(schedule: str, step: int, total_steps: int) -> float:
    """The learning rates' multiplier at optimiser step ``step`` (0-based) of ``total_steps``."""
    if schedule == "constant":
        return 1.0
    return 0.5 * (1.0 + math.cos(math.pi * min(step, total_steps) / total_steps))


def check_schedule(schedule: str) -> None:
    """Raise :class:`ValueError` unless ``schedule`` is one of :data:`LR_SCHEDULES`."""
    if schedule not in LR_SCHEDULES:
        raise ValueError(f"lr_schedule {schedule!r}: one of {', '.join(LR_SCHEDULES)}")


def scheduler(opt: torch.optim.Optimizer, schedule: str, total_steps: int) -> torch.optim.lr_scheduler.LambdaLR:
    """A scheduler stepping ``opt``'s rates along ``schedule`` over ``total_steps`` optimiser steps
    (call its ``step()`` after each ``opt.step()``; its ``state_dict`` goes into a checkpoint)."""
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: lr_factor(schedule, step, total_steps))
