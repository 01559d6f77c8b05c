"""Verb lexicon and command mapping, and the lexicon report over the real IIT-V2C annotations."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from v2c_common.language import parse
from v2c_executor.lexicon import Refusal, map_command
from v2c_executor.lexicon_report import build_report, main
from v2c_executor.primitives import PRIMITIVES


@pytest.mark.parametrize(
    ("text", "primitive", "sides", "objects"),
    [
        ("righthand take milk box", "take", ("right",), ("milk box",)),
        ("lefthand get cup", "take", ("left",), ("cup", "mug")),
        ("righthand put knife", "place", ("right",), ("knife",)),
        ("righthand shift pan", "carry", ("right",), ("pan",)),
        ("righthand move bowl", "carry", ("right",), ("bowl",)),
        ("bothhand carry tray", "carry", ("left", "right"), ("tray",)),
        ("lefthand cut fruit", "cut", ("left",), ("orange", "apple", "lemon")),
        ("righthand stir pan handle", "stir", ("right",), ("pan",)),
        ("righthand pour water to cup", "pour", ("right",), ("bottle",)),
        ("lefthand carry coffee", "carry", ("left",), ("kettle",)),
        ("righthand stir coffee", "stir", ("right",), ("cup", "mug")),
        ("lefthand mix egg", "stir", ("left",), ("bowl",)),
        ("lefthand take egg", "take", ("left",), ("egg",)),
    ],
)
def test_verbs_synonyms_hands_and_objects_map(text: str, primitive: str, sides: tuple, objects: tuple) -> None:
    plan = map_command(parse(text))
    assert (plan.primitive, plan.sides, plan.objects) == (primitive, sides, objects)
    assert plan.primitive in PRIMITIVES


def test_pour_without_target_means_a_container() -> None:
    plan = map_command(parse("righthand pour milk"))
    assert plan.targets and "cup" in plan.targets and "milk box" not in plan.targets
    assert map_command(parse("righthand pour milk to bowl")).targets == ("bowl",)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("garbage", "not actionable"),
        ("body walk", "not actionable"),
        ("righthand cook", "not actionable"),
        ("lefthand open cabinet", "no primitive for the verb 'open'"),
        ("righthand take pancake", "no object model for 'pancake'"),
        ("righthand carry coffee bag", "no object model for 'coffee bag'"),
        ("righthand pour oil to pan", "no object model for 'oil'"),
        ("bothhand cut fruit", "one-hand"),
    ],
)
def test_refusals_name_their_reason(text: str, reason: str) -> None:
    with pytest.raises(Refusal, match=reason):
        map_command(parse(text))


def test_every_actionable_dev_command_is_mapped_or_refused(iit_v2c_dev: Path, tmp_path: Path, capsys) -> None:
    from v2c_common.annotations import read_annotations

    texts = [r.command for r in read_annotations(iit_v2c_dev)]
    report = build_report(texts)
    assert report.unparsable == 0
    assert report.mapped + sum(report.reasons.values()) == report.actionable > 5000
    assert report.mapped / report.actionable > 0.5
    assert {"take", "place", "carry", "pour", "transfer", "cut", "stir", "reach"} <= set(report.primitives)
    out = tmp_path / "lexicon.json"
    assert main([str(iit_v2c_dev), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "mapped to a primitive plan" in printed and "refusal reason" in printed
    figures = json.loads(out.read_text())
    assert figures["mapped"] == report.mapped and figures["refusal_reasons"] == dict(report.reasons.most_common())


def test_report_rejects_a_missing_file(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path / "nope.txt")]) == 2
    assert "v2c-lexicon-report:" in capsys.readouterr().err
