"""Translation metrics: the wrapper returns pycocoevalcap's numbers unchanged; exact, task and per-slot
accuracy; the naming ceiling."""

from __future__ import annotations

import pytest
from pycocoevalcap.bleu.bleu import Bleu
from pycocoevalcap.cider.cider import Cider
from pycocoevalcap.meteor.meteor import Meteor
from pycocoevalcap.rouge.rouge import Rouge
from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

from v2c_translator.evaluation import (
    COCO_METRICS,
    coco_scores,
    command_accuracy,
    commonest_spellings,
    confusions_table,
    examples_table,
    model_label,
    naming_ceiling,
    naming_table,
    results_table,
    score,
    slot_confusions,
    spelling_table,
    task_of,
)

REFS = {
    "a": ["righthand take milk box"],
    "b": ["lefthand open cabinet"],
    "c": ["righthand pour milk to cup"],
    "d": ["bothhand transfer egg to pan"],
    "e": ["garbage"],
}
HYPS = {
    "a": "righthand take milk box",
    "b": "righthand open cabinet",
    "c": "righthand pour milk to bowl",
    "d": "bothhand carry egg",
    "e": "garbage",
}


def test_coco_scores_are_pycocoevalcaps_own_numbers() -> None:
    ours = coco_scores(REFS, HYPS)
    tok = PTBTokenizer()
    gts = tok.tokenize({k: [{"caption": c} for c in v] for k, v in REFS.items()})
    res = tok.tokenize({k: [{"caption": v}] for k, v in HYPS.items()})
    bleu, _ = Bleu(4).compute_score(gts, res)
    meteor, _ = Meteor().compute_score(gts, res)
    rouge, _ = Rouge().compute_score(gts, res)
    cider, _ = Cider().compute_score(gts, res)
    direct = dict(zip(COCO_METRICS, [*bleu, meteor, rouge, cider], strict=True))
    assert ours == direct
    assert 0.0 < ours["BLEU_4"] < ours["BLEU_1"] < 1.0 and ours["CIDEr"] > 0.0


def test_coco_scores_rejects_mismatched_clips() -> None:
    with pytest.raises(ValueError, match="differ"):
        coco_scores(REFS, {"a": "garbage"})


def test_exact_and_slot_accuracy() -> None:
    refs = [REFS[k][0] for k in "abcde"]
    hyps = [HYPS[k] for k in "abcde"]
    acc = command_accuracy(refs, hyps)
    assert acc["exact_match"] == pytest.approx(2 / 5)
    assert acc["task_acc"] == pytest.approx(2 / 5)  # no other spelling among them
    assert acc["hand_acc"] == pytest.approx(4 / 5)  # b has the wrong hand
    assert acc["verb_acc"] == pytest.approx(4 / 5)  # d: carry for transfer
    assert acc["object_acc"] == pytest.approx(5 / 5)
    assert acc["target_acc"] == pytest.approx(3 / 5)  # c: bowl for cup; d: no target
    bad = command_accuracy(["righthand take cup"], ["righthand take xyzzy"])
    assert bad == {
        "exact_match": 0.0,
        "task_acc": 0.0,
        "hand_acc": 0.0,
        "verb_acc": 0.0,
        "object_acc": 0.0,
        "target_acc": 0.0,
        "parse_rate": 0.0,
    }
    with pytest.raises(ValueError):
        command_accuracy(["garbage"], [])


def test_task_accuracy_and_naming_ceiling() -> None:
    # one video named two ways: the milk box is taken (the catalog's actor) in both
    assert (
        task_of("righthand take milk")
        == task_of("righthand take milk box")
        == (
            "righthand",
            "take",
            "milk box",
            None,
            None,
        )
    )
    assert task_of("lefthand take milk") != task_of("righthand take milk")
    # the same carrier and cup, other contents: other videos
    assert task_of("righthand pour milk to cup") != task_of("righthand pour coffee to cup")
    assert task_of("righthand reach pan handle") == task_of("righthand reach pan")
    assert task_of("lefthand open cabinet") == "lefthand open cabinet"  # not a SIM-V2C task: its own
    acc = command_accuracy(["righthand take milk", "righthand take milk box"], ["righthand take milk box"] * 2)
    assert acc["exact_match"] == 0.5 and acc["task_acc"] == 1.0 and acc["object_acc"] == 0.5

    train = ["righthand take milk box"] * 2 + ["righthand take milk", "lefthand take cup", "lefthand take bowl"]
    table = naming_table(train)
    assert table[task_of("righthand take milk")] == "righthand take milk box"
    assert naming_table(["righthand take milk", "righthand take milk box"]) == {
        task_of("righthand take milk"): "righthand take milk"  # a tie: the alphabetically first
    }
    refs = ["righthand take milk", "righthand take milk box", "lefthand take cup", "lefthand take spoon"]
    # the milk spelt the other way and the spoon (never seen in training) are out of reach
    assert naming_ceiling(train, refs) == pytest.approx(2 / 4)
    assert naming_ceiling(refs[1:], refs[1:]) == pytest.approx(1.0)  # every task spelt one way
    assert naming_ceiling(refs, refs) == pytest.approx(3 / 4)  # the milk's tie goes to "milk"
    with pytest.raises(ValueError, match="at least one"):
        naming_ceiling(train, [])
    assert commonest_spellings(train) == ["righthand take milk box"] * 3 + ["lefthand take cup", "lefthand take bowl"]
    assert commonest_spellings(["lefthand open cabinet", "garbage"]) == ["lefthand open cabinet", "garbage"]
    assert spelling_table(train) == {"righthand take milk": "righthand take milk box"}  # only what changes
    assert spelling_table(["lefthand open cabinet", "garbage"]) == {}


def test_tables() -> None:
    ids = list("abcde")
    m = score(ids, [REFS[k][0] for k in ids], [HYPS[k] for k in ids])
    assert m == {
        **coco_scores(REFS, HYPS),
        **command_accuracy([REFS[k][0] for k in ids], [HYPS[k] for k in ids]),
        "clips": 5,
    }
    table = results_table([("Attention (ours) LSTM", "efficientnet-lite0", m)])
    head, rule, row = table.strip().splitlines()
    assert head.startswith("| Model | Feature | BLEU_1 |") and "CIDEr" in head
    assert row.count("|") == head.count("|") == rule.count("|")
    assert f"{m['BLEU_4']:.3f}" in row and "40.0%" in row
    ex = examples_table(ids, [REFS[k][0] for k in ids], [HYPS[k] for k in ids], k=3)
    assert len(ex.strip().splitlines()) == 5 and "✓" in ex and "✗" in ex
    paper, cells = {"arch": "paper", "rnn": "gru"}, {"arch": "cellattention", "rnn": "lstm", "duration": True}
    assert model_label({"model": paper}) == "Nguyen et al. 2018 GRU"
    assert (
        model_label({"model": cells, "members": [{}, {}, {}]}) == "Cell attention (ours) LSTM + duration, ensemble of 3"
    )


def test_slot_confusions() -> None:
    refs = [REFS[k][0] for k in "abcde"] + [
        "righthand take milk box",
        "righthand take milk box",
        "lefthand take orange",
    ]
    hyps = [HYPS[k] for k in "abcde"] + ["righthand take milk", "righthand take milk", "lefthand take xyzzy"]
    objects = slot_confusions(refs, hyps, "object")
    assert objects == [
        {"truth": "milk box", "predicted": "milk", "count": 2, "of": 3},
        {"truth": "orange", "predicted": "(no parse)", "count": 1, "of": 1},
    ]
    targets = slot_confusions(refs, hyps, "target", k=2)  # ties by truth: "-" (no target) sorts first
    assert targets == [
        {"truth": "-", "predicted": "(no parse)", "count": 1, "of": 6},
        {"truth": "cup", "predicted": "bowl", "count": 1, "of": 1},
    ]
    assert [(c["predicted"], c["count"], c["of"]) for c in slot_confusions(refs, hyps, "hand")] == [
        ("(no parse)", 1, 2),
        ("righthand", 1, 2),
    ]
    assert slot_confusions(refs[:5], refs[:5]) == []
    table = confusions_table(objects).strip().splitlines()
    assert table[0] == "| True object | Predicted | Clips | Of |" and table[2] == "| milk box | milk | 2 | 3 |"
    with pytest.raises(ValueError, match="unknown slot"):
        slot_confusions(refs, hyps, "colour")
    with pytest.raises(ValueError, match="not a command"):
        slot_confusions(["take it"], ["garbage"])
