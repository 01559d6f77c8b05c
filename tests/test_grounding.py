"""Grounded decoding (v2c_translator.grounding): which words name nothing seen, the grammar of
commands naming seen objects, and the constrained beam search on a real (untrained) model."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from v2c_translator.grounding import GroundedGrammar, GroundingConfig, is_container, unseen
from v2c_translator.inference import Translation, Translator
from v2c_translator.models import BOS_ID, EOC_ID, beam_decode


def test_unseen_finds_the_first_phrase_that_names_nothing_seen() -> None:
    seen = {"orange", "pan", "table"}
    assert unseen("lefthand transfer fruit to bowl", seen) == (("lefthand", "transfer", "fruit", "to"), "bowl")
    assert unseen("lefthand transfer egg to bowl", seen) == (("lefthand", "transfer"), "egg")  # the object first
    assert unseen("lefthand transfer fruit to pan", seen) is None  # fruit names the orange
    assert unseen("righthand reach pan handle", seen) is None  # a part names its object
    assert unseen("righthand take milk", {"milk box"}) is None  # an alias
    assert unseen("righthand open cabinet", seen) == (("righthand", "open"), "cabinet")  # no model at all
    assert unseen("garbage", seen) is None  # a label names nothing
    assert unseen("take take take", seen) is None  # not a command: nothing to ground


def test_the_grammar_spells_only_commands_naming_seen_objects() -> None:
    words = {"righthand", "lefthand", "take", "transfer", "reach", "to", "milk", "box", "cup", "bowl", "fruit"}
    g = GroundedGrammar({"milk box", "bowl"}, words)
    assert g.phrases[False] == (("bowl",), ("milk",), ("milk", "box"))
    assert g.phrases[True] == (("bowl",), ("milk", "box"))  # milk is stirred in a cup, and none is seen
    assert g.next_words([]) == {"righthand", "lefthand"}  # bothhand is not in the vocabulary
    assert g.next_words(["righthand"]) == {"take", "transfer", "reach"}
    assert g.next_words(["righthand", "take"]) == {"bowl", "milk"}
    assert g.next_words(["righthand", "take", "milk"]) == {"box", "to"} and g.may_end(["righthand", "take", "milk"])
    assert not g.may_end(["righthand", "take"])
    for text in ("righthand take milk box", "lefthand transfer milk to bowl", "righthand reach bowl"):
        assert g.accepts(text), text
    for text in ("righthand take cup", "righthand take fruit", "righthand transfer milk to cup", "take milk"):
        assert not g.accepts(text), text
    assert not g.next_words(["righthand", "take", "milk", "box", "to", "cup"])
    assert GroundedGrammar({"knife"}, words).empty  # no seen object has a name the vocabulary spells


def test_a_stirred_content_is_grounded_in_its_container_and_a_poured_one_in_its_carrier() -> None:
    """``stir coffee`` stirs in a cup, ``take coffee`` takes the kettle: the grammar and
    :func:`unseen` read a stir verb's content as the executor does."""
    assert unseen("righthand stir coffee", {"cup", "spoon"}) is None
    assert unseen("righthand stir coffee", {"kettle", "spoon"}) == (("righthand", "stir"), "coffee")
    assert unseen("righthand take coffee", {"kettle"}) is None
    assert unseen("righthand take coffee", {"cup"}) == (("righthand", "take"), "coffee")
    assert unseen("lefthand pour water to bowl", {"bottle", "bowl"}) is None
    words = {
        "righthand",
        "take",
        "stir",
        "pour",
        "to",
        "coffee",
        "water",
        "bottle",
        "cup",
        "kettle",
        "spoon",
        "egg",
        "bowl",
    }
    g = GroundedGrammar({"cup", "spoon", "bottle"}, words)
    assert g.next_words(["righthand", "stir"]) == {"coffee", "cup", "spoon", "bottle", "water"}
    assert g.next_words(["righthand", "take"]) == {"cup", "spoon", "bottle", "water"}  # no kettle seen
    assert g.accepts("righthand pour water to cup") and not g.accepts("righthand pour coffee to cup")
    assert not GroundedGrammar({"egg"}, words).accepts("righthand stir egg")  # the egg is stirred in a bowl
    assert GroundedGrammar({"egg", "bowl"}, words).accepts("righthand stir egg")


def test_a_target_names_another_seen_object_than_the_object() -> None:
    """The executor never acts on an object into itself: a target that can only name the object
    names nothing seen, and the grammar spells no such target (nor a ``to`` with none left)."""
    assert unseen("lefthand transfer fruit to fruit", {"orange", "bowl"}) == (
        ("lefthand", "transfer", "fruit", "to"),
        "fruit",
    )
    assert unseen("lefthand transfer orange to fruit", {"orange", "bowl"}) == (
        ("lefthand", "transfer", "orange", "to"),
        "fruit",
    )
    assert unseen("lefthand transfer fruit to fruit", {"orange", "apple"}) is None  # two fruits
    assert unseen("lefthand transfer orange to fruit", {"orange", "apple"}) is None
    words = {"lefthand", "transfer", "to", "fruit", "orange", "bowl"}
    g = GroundedGrammar({"orange", "bowl"}, words)
    assert g.next_words(["lefthand", "transfer", "fruit", "to"]) == {"bowl"}
    assert g.accepts("lefthand transfer orange to bowl") and not g.accepts("lefthand transfer fruit to orange")
    assert g.next_words(["lefthand", "transfer", "bowl"]) == {"to"}  # to the orange (as fruit or orange)
    alone = GroundedGrammar({"orange"}, words)
    assert (
        alone.may_end(["lefthand", "transfer", "fruit"])
        and alone.next_words(["lefthand", "transfer", "fruit"]) == set()
    )
    assert GroundedGrammar({"orange", "apple"}, words).accepts("lefthand transfer fruit to fruit")


def test_a_repaired_target_is_a_seen_container_when_there_is_one() -> None:
    """The real language's targets are containers (565 of 590): with one besides the object seen,
    the grammar spells no other target; with none, any other seen object may be the target."""
    assert is_container("pan") and is_container("cup") and not is_container("orange")
    assert not is_container("table") and not is_container("cereal box")  # no model: not a container
    words = {"lefthand", "transfer", "to", "fruit", "orange", "apple", "pan", "bowl"}
    after = ["lefthand", "transfer", "fruit", "to"]
    assert GroundedGrammar({"orange", "apple", "pan"}, words).next_words(after) == {"pan"}
    assert GroundedGrammar({"orange", "apple"}, words).next_words(after) == {"fruit", "orange", "apple"}
    both = GroundedGrammar({"orange", "apple", "pan", "bowl"}, words)
    assert both.next_words(["lefthand", "transfer", "orange", "to"]) == {"pan", "bowl"}
    # the object is the only container: the target is another seen object
    assert both.next_words(["lefthand", "transfer", "bowl", "to"]) == {"pan"}
    assert GroundedGrammar({"orange", "bowl"}, words).next_words(["lefthand", "transfer", "bowl", "to"]) == {
        "fruit",
        "orange",
    }


def test_grounding_config_rejects_nonsense() -> None:
    with pytest.raises(ValueError, match="beam"):
        GroundingConfig(beam=0)
    with pytest.raises(ValueError, match="min_ratio"):
        GroundingConfig(min_ratio=0.0)


@pytest.fixture(scope="module")
def untrained(tmp_path_factory: pytest.TempPathFactory) -> Translator:
    return Translator.create_untrained(tmp_path_factory.mktemp("m") / "untrained", hidden=64)


def _logprob(tr: Translator, f: np.ndarray, m: np.ndarray, ids: list[int]) -> float:
    """The model's own log-probability of ``ids``, one teacher-forced step at a time."""
    feats = torch.as_tensor(f[None], dtype=torch.float32)
    memory = tr.model.encode(feats, torch.as_tensor(m[None]))
    state = tr.model.init_state(memory)
    prev, total = torch.tensor([BOS_ID]), 0.0
    with torch.no_grad():
        for t, i in enumerate(ids):
            logits, state = tr.model.step(memory, state, prev, t)
            total += float(logits.log_softmax(-1)[0, i])
            prev = torch.tensor([i])
    return total


def test_constrained_beam_keeps_the_words_before_and_scores_with_the_model(untrained: Translator) -> None:
    rng = np.random.default_rng(0)
    f, m = untrained._prepare(rng.standard_normal((30, untrained.feature_dim)).astype(np.float32))
    first = Translation("righthand take cup", 1e-30, ["righthand", "take", "cup"])
    cfg = GroundingConfig(beam=4, min_ratio=1e-9)
    with torch.no_grad():
        g = untrained.ground(f, m, first, {"milk box"}, cfg)
    assert g.ungrounded == "righthand take cup"
    assert g.text in ("righthand take milk", "righthand take milk box") or g.text.startswith(
        ("righthand take milk to ", "righthand take milk box to ")
    )
    assert unseen(g.text, {"milk box"}) is None
    ids = [untrained.vocab.id(w) for w in g.tokens] + [EOC_ID]
    assert math.isclose(math.log(g.confidence), _logprob(untrained, f, m, ids), rel_tol=1e-4)
    # the decoder's own command wins when the grounded one is not min_ratio as probable
    sure = Translation("righthand take cup", 1.0, ["righthand", "take", "cup"])
    with torch.no_grad():
        assert untrained.ground(f, m, sure, {"milk box"}, GroundingConfig(min_ratio=1.0)) is sure
        assert untrained.ground(f, m, sure, {"cup"}, cfg) is sure  # it names what the robot sees
        # a target that can only be the object itself is grounded among the other seen objects
        itself = Translation("lefthand transfer fruit to fruit", 1e-30, "lefthand transfer fruit to fruit".split())
        g = untrained.ground(f, m, itself, {"orange", "bowl"}, cfg)
        assert g.ungrounded == itself.text and g.text.startswith("lefthand transfer fruit to bowl"), g
        assert untrained.ground(f, m, itself, {"orange"}, cfg) is itself  # nothing else to name: refused later
        # with a container seen, the target is the container, not the other fruit (seed 7,000,039)
        bowl = Translation("lefthand transfer fruit to bowl", 1e-30, "lefthand transfer fruit to bowl".split())
        g = untrained.ground(f, m, bowl, {"orange", "apple", "pan"}, cfg)
        assert g.text.startswith("lefthand transfer fruit to pan"), g


def test_the_committed_model_grounds_a_fixture_clip_when_the_seen_reading_is_probable_enough() -> None:
    """The committed model reads the fixture bag's cut_5 clip (a reach for the spoon) as naming an
    object the robot below does not see (*kettle*, tests/fixtures/translator_clips.json). The
    grounded alternative keeps the words before that object, names only seen objects, and replaces
    the decoder's command exactly when its probability is at least ``min_ratio`` of the decoder's;
    without objects, or with grounding off, the command is the decoder's."""
    from v2c_translator.bag import read_clips

    fixtures = Path(__file__).resolve().parent / "fixtures"
    (frames,) = [f for c, f in read_clips(fixtures / "translator_clips") if c == "S00018_cam01_S00018_cut_5"]
    tr = Translator.load(Path(__file__).resolve().parents[1] / "models" / "translator")
    seen = {"spoon", "spatula", "bowl", "orange", "table"}
    plain = tr.translate_frames(frames)
    found = unseen(plain.text, seen)
    assert found is not None, plain
    kept_words, _ = found
    grounded = tr.translate_frames(frames, seen=seen, grounding=GroundingConfig(min_ratio=1e-12))
    assert grounded.ungrounded == plain.text and grounded.text != plain.text
    assert unseen(grounded.text, seen) is None and grounded.text.startswith(" ".join(kept_words) + " ")
    ratio = grounded.confidence / plain.confidence
    assert 0.0 < ratio < 1.0
    assert tr.translate_frames(frames, seen=seen, grounding=GroundingConfig(min_ratio=ratio * 0.9)) == grounded
    assert tr.translate_frames(frames, seen=seen, grounding=GroundingConfig(min_ratio=min(ratio * 1.1, 1.0))) == plain
    assert tr.translate_frames(frames, seen=None) == plain
    assert tr.translate_frames(frames, seen=seen, grounding=GroundingConfig(enabled=False)) == plain


def test_beam_without_constraint_is_unchanged_and_a_dead_end_finishes_nothing(untrained: Translator) -> None:
    f, m = untrained._prepare(np.random.default_rng(2).standard_normal((30, untrained.feature_dim)).astype(np.float32))
    feats, mask = torch.as_tensor(f[None]), torch.as_tensor(m[None])
    with torch.no_grad():
        free = beam_decode(untrained.model, feats, mask, 3)
        everything = beam_decode(untrained.model, feats, mask, 3, allowed=lambda ids: range(len(untrained.vocab)))
        assert free[0] == everything[0] and math.isclose(free[1], everything[1], rel_tol=1e-6)
        assert beam_decode(untrained.model, feats, mask, 3, allowed=lambda ids: []) == ([], -math.inf)


def test_the_cli_refuses_a_bad_min_ratio_and_unknown_objects(capsys: pytest.CaptureFixture[str]) -> None:
    from v2c_translator import translate_cli

    with pytest.raises(SystemExit) as e:
        translate_cli.main(["clip", "--objects", "cup", "--min-ratio", "0"])
    assert e.value.code == 2 and "min_ratio" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        translate_cli.main(["clip", "--objects", "cup, milk box,spatulaa"])
    assert e.value.code == 2 and "no catalog object is called 'spatulaa'" in capsys.readouterr().err
