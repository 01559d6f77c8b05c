"""The learning-rate schedules the trainers share (``v2c_translator.schedule``)."""

from __future__ import annotations

import math

import pytest
import torch

from v2c_translator.schedule import check_schedule, lr_factor, scheduler


def test_cosine_falls_from_the_rate_to_zero_over_the_budget_and_constant_stays() -> None:
    assert [lr_factor("constant", s, 8) for s in (0, 4, 8)] == [1.0, 1.0, 1.0]
    assert lr_factor("cosine", 0, 8) == 1.0
    assert lr_factor("cosine", 4, 8) == pytest.approx(0.5)
    assert lr_factor("cosine", 2, 8) == pytest.approx(0.5 * (1 + math.cos(math.pi / 4)))
    assert lr_factor("cosine", 8, 8) == pytest.approx(0.0, abs=1e-12)
    assert lr_factor("cosine", 12, 8) == pytest.approx(0.0, abs=1e-12)  # past the budget: stays at zero


def test_the_scheduler_sets_the_optimisers_rate_step_by_step() -> None:
    opt = torch.optim.Adam([torch.nn.Parameter(torch.zeros(2))], lr=1e-3)
    sched = scheduler(opt, "cosine", 4)
    rates = [opt.param_groups[0]["lr"]]
    for _ in range(4):
        opt.step()
        sched.step()
        rates.append(opt.param_groups[0]["lr"])
    assert rates == pytest.approx(
        [1e-3, 1e-3 * (1 + math.cos(math.pi / 4)) / 2, 5e-4, 1e-3 * (1 - math.cos(math.pi / 4)) / 2, 0.0]
    )
    opt = torch.optim.Adam([torch.nn.Parameter(torch.zeros(2))], lr=1e-3)
    sched = scheduler(opt, "constant", 4)
    opt.step()
    sched.step()
    assert opt.param_groups[0]["lr"] == 1e-3  # exactly: a constant run is the run without a scheduler


def test_an_unknown_schedule_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="lr_schedule 'linear': one of constant, cosine"):
        check_schedule("linear")
