"""Translation metrics: the COCO caption scorers (pycocoevalcap), exact match and per-slot accuracy.

The COCO scorers are used unchanged, as the paper did: captions go through the PTB tokenizer
(Java) and then BLEU_1-4, METEOR (Java), ROUGE_L and CIDEr. Exact match compares the whole
command; per-slot accuracy compares the hand, verb, object and target of
:func:`v2c_common.language.parse` (a prediction that does not parse gets every slot wrong); task
accuracy compares what the commands show, spelling aside (:func:`task_of`: SIM-V2C, like IIT-V2C,
names one object by several words), and :func:`naming_ceiling` is the exact match that a model
recognising every clip's task would reach by spelling it as the training split most often does.
``main`` is ``v2c-eval translation``: it scores model folders on dataset splits and writes a
results table in the paper's layout (rows: model × feature extractor), the commonest slot
confusions, and (in its JSON) every clip's prediction.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections import Counter
from collections.abc import Hashable, Iterable, Sequence
from pathlib import Path

from v2c_common.annotations import read_annotations
from v2c_common.language import CommandParseError, parse

COCO_METRICS: tuple[str, ...] = ("BLEU_1", "BLEU_2", "BLEU_3", "BLEU_4", "METEOR", "ROUGE_L", "CIDEr")
SLOTS: tuple[str, ...] = ("hand", "verb", "object", "target")
ARCH_NAMES = {
    "paper": "Nguyen et al. 2018",
    "meanpool": "Mean-pool",
    "seq2seq": "Seq2seq state injection",
    "attention": "Attention (ours)",
    "cellattention": "Cell attention (ours)",
}


@functools.cache
def _meteor():
    """One METEOR scorer (a Java process; starting it takes seconds) kept for the life of the process."""
    from pycocoevalcap.meteor.meteor import Meteor

    return Meteor()


def coco_scores(refs: dict[str, list[str]], hyps: dict[str, str]) -> dict[str, float]:
    """The COCO caption metrics of ``hyps`` against ``refs`` (same keys), exactly as pycocoevalcap computes them.

    Args:
        refs: clip id → reference commands (at least one).
        hyps: clip id → predicted command.

    Returns:
        ``{"BLEU_1": ..., "BLEU_4": ..., "METEOR": ..., "ROUGE_L": ..., "CIDEr": ...}`` (fractions, CIDEr unbounded).

    Raises:
        ValueError: the keys differ, a clip has no reference, or there is nothing to score.
    """
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    if refs.keys() != hyps.keys():
        raise ValueError(f"references and predictions differ in clips ({len(refs)} vs {len(hyps)})")
    if not refs:
        raise ValueError("nothing to score: no clips")
    if any(not r for r in refs.values()):
        raise ValueError("every clip needs at least one reference")
    # one tokenizer run (one JVM start) for both sides; it tokenizes line by line, so this is the
    # same as tokenizing references and predictions separately
    both = {("ref", k): [{"caption": c} for c in v] for k, v in refs.items()}
    both |= {("hyp", k): [{"caption": v}] for k, v in hyps.items()}
    tokens = PTBTokenizer().tokenize(both)
    gts = {k: tokens[("ref", k)] for k in refs}
    res = {k: tokens[("hyp", k)] for k in hyps}
    out: dict[str, float] = {}
    bleu, _ = Bleu(4).compute_score(gts, res, verbose=0)
    out |= {f"BLEU_{i + 1}": float(b) for i, b in enumerate(bleu)}
    out["METEOR"] = float(_meteor().compute_score(gts, res)[0])
    out["ROUGE_L"] = float(Rouge().compute_score(gts, res)[0])
    out["CIDEr"] = float(Cider().compute_score(gts, res)[0])
    return out


def _slots(text: str) -> dict[str, object] | None:
    try:
        c = parse(text)
    except CommandParseError:
        return None
    return {"hand": c.hand, "verb": c.verb, "object": c.label or c.object, "target": c.target}


def _pair_slots(ref: str, hyp: str) -> tuple[dict[str, object], dict[str, object] | None]:
    """The slots of a reference (which must parse) and of a prediction (``None`` when it does not)."""
    rs = _slots(ref)
    if rs is None:
        raise ValueError(f"reference {ref!r} is not a command of the language")
    return rs, _slots(hyp)


@functools.cache
def _sim_tasks() -> dict:
    from v2c_translator.dataset.catalog import TASK_BY_TEXT  # the simulator's catalog: loaded on first use

    return TASK_BY_TEXT


def task_of(command: str) -> Hashable:
    """What a command shows, its spelling aside.

    A SIM-V2C command (:data:`v2c_translator.dataset.catalog.TASK_BY_TEXT`) is its hand, verb,
    the catalog object acted on, the target object and the content poured or stirred: ``righthand
    take milk`` and ``righthand take milk box`` are both ``("righthand", "take", "milk box",
    None, None)``, one video named two ways. Any other text (an IIT-V2C command the simulator
    cannot show, a label, a prediction that does not parse) is its own task.
    """
    t = _sim_tasks().get(command)
    return command if t is None else (t.command.hand, t.command.verb, t.actor, t.target, t.content)


def naming_table(commands: Iterable[str]) -> dict[Hashable, str]:
    """The commonest spelling of each task (:func:`task_of`) among ``commands``; ties go to the
    alphabetically first."""
    counts: dict[Hashable, Counter[str]] = {}
    for c in commands:
        counts.setdefault(task_of(c), Counter())[c] += 1
    return {task: min(c, key=lambda text: (-c[text], text)) for task, c in counts.items()}


def spelling_table(commands: Iterable[str]) -> dict[str, str]:
    """The spellings among ``commands`` that are not the commonest of their task there
    (:func:`naming_table`) → the commonest: ``{"righthand take milk": "righthand take milk box"}``
    where ``commands`` say ``take milk box`` more often. The translator respells its commands with
    a model folder's table (:data:`v2c_translator.inference.SPELLINGS`)."""
    commands = list(commands)
    table = naming_table(commands)
    return {c: table[task_of(c)] for c in sorted(set(commands)) if table[task_of(c)] != c}


def commonest_spellings(commands: Sequence[str]) -> list[str]:
    """``commands`` each respelt the way ``commands`` most often spell its task (:func:`spelling_table`):
    ``righthand take milk`` becomes ``righthand take milk box`` where that spelling is the commoner.
    Commands that are no SIM-V2C task (:func:`task_of`) stay as they are."""
    table = spelling_table(commands)
    return [table.get(c, c) for c in commands]


def naming_ceiling(train_commands: Iterable[str], refs: Sequence[str]) -> float:
    """The exact match (fraction) of a model that recognises every clip's task and spells it as
    ``train_commands`` most often do (:func:`naming_table`): about the best a model trained on them
    can do where one task has several spellings chosen apart from what the video shows (as
    SIM-V2C's generator chooses them). A task the training commands never show counts as a miss."""
    if not refs:
        raise ValueError("need at least one reference")
    table = naming_table(train_commands)
    return sum(table.get(task_of(r)) == r for r in refs) / len(refs)


def command_accuracy(refs: Sequence[str], hyps: Sequence[str]) -> dict[str, float]:
    """Exact-match, task and per-slot accuracy (fractions) of ``hyps`` against single references ``refs``.

    Returns:
        ``{"exact_match", "task_acc", "hand_acc", "verb_acc", "object_acc", "target_acc",
        "parse_rate"}``; ``task_acc``: the same task as the reference, spelling aside
        (:func:`task_of`); for labels (``garbage`` ...) the object slot is the label's words and
        the rest ``None``.
    """
    if len(refs) != len(hyps) or not refs:
        raise ValueError(f"need equally many (>0) references and predictions, got {len(refs)} and {len(hyps)}")
    hits = dict.fromkeys(SLOTS, 0)
    exact = parsed = task = 0
    for r, h in zip(refs, hyps, strict=True):
        exact += r == h
        task += task_of(r) == task_of(h)
        rs, hs = _pair_slots(r, h)
        if hs is None:
            continue
        parsed += 1
        for s in SLOTS:
            hits[s] += rs[s] == hs[s]
    n = len(refs)
    slots = {f"{s}_acc": hits[s] / n for s in SLOTS}
    return {"exact_match": exact / n, "task_acc": task / n, **slots, "parse_rate": parsed / n}


def score(clip_ids: Sequence[str], refs: Sequence[str], hyps: Sequence[str]) -> dict[str, float]:
    """Every translation metric of one split: COCO metrics plus :func:`command_accuracy`."""
    if len(set(clip_ids)) != len(clip_ids):
        raise ValueError("clip ids must be unique")
    coco = coco_scores({c: [r] for c, r in zip(clip_ids, refs, strict=True)}, dict(zip(clip_ids, hyps, strict=True)))
    return {**coco, **command_accuracy(refs, hyps), "clips": len(clip_ids)}


def _words(value: object) -> str:
    """A slot's value as text: ``milk box`` for ``("milk", "box")``, ``-`` for none."""
    if isinstance(value, tuple):
        return " ".join(value) or "-"
    return "-" if value is None else str(value)


def slot_confusions(refs: Sequence[str], hyps: Sequence[str], slot: str = "object", k: int = 10) -> list[dict]:
    """The ``k`` commonest wrong values of one slot: which true value was read as which.

    Args:
        refs: reference commands (each must parse).
        hyps: predictions; one that does not parse is counted as ``(no parse)``.
        slot: ``hand``, ``verb``, ``object`` (a label's words for labels) or ``target``.
        k: most rows returned.

    Returns:
        ``[{"truth", "predicted", "count", "of"}]``, most frequent first (ties by truth, then
        prediction); ``of`` is how many references have that true value.
    """
    if slot not in SLOTS:
        raise ValueError(f"unknown slot {slot!r}; one of {', '.join(SLOTS)}")
    if len(refs) != len(hyps):
        raise ValueError(f"need equally many references and predictions, got {len(refs)} and {len(hyps)}")
    totals: Counter[str] = Counter()
    wrong: Counter[tuple[str, str]] = Counter()
    for r, h in zip(refs, hyps, strict=True):
        rs, hs = _pair_slots(r, h)
        truth = _words(rs[slot])
        totals[truth] += 1
        pred = "(no parse)" if hs is None else _words(hs[slot])
        if pred != truth:
            wrong[truth, pred] += 1
    rows = sorted(wrong.items(), key=lambda kv: (-kv[1], kv[0]))[:k]
    return [{"truth": t, "predicted": p, "count": n, "of": totals[t]} for (t, p), n in rows]


def confusions_table(confusions: Sequence[dict], slot: str = "object") -> str:
    """A Markdown table of :func:`slot_confusions`' rows."""
    lines = [f"| True {slot} | Predicted | Clips | Of |", "|---|---|---:|---:|"]
    lines += [f"| {c['truth']} | {c['predicted']} | {c['count']} | {c['of']} |" for c in confusions]
    return "\n".join(lines) + "\n"


ACC_COLUMNS: tuple[str, ...] = ("exact_match", "hand_acc", "verb_acc", "object_acc", "target_acc")


def results_table(rows: Sequence[tuple[str, str, dict[str, float]]]) -> str:
    """A Markdown table in the paper's layout: one row per (model, feature extractor).

    Args:
        rows: ``(model name, extractor name, metrics from score())``.
    """
    head = ["Model", "Feature", *COCO_METRICS, "Exact", "Hand", "Verb", "Object", "Target"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for model, ext, m in rows:
        cells = [model, ext, *(f"{m[k]:.3f}" for k in COCO_METRICS), *(f"{100 * m[k]:.1f}%" for k in ACC_COLUMNS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def examples_table(clip_ids: Sequence[str], refs: Sequence[str], hyps: Sequence[str], k: int = 8) -> str:
    """A Markdown table of ``k`` predictions beside the ground truth (evenly spread over the split)."""
    n = len(clip_ids)
    picks = sorted({round(i * (n - 1) / max(k - 1, 1)) for i in range(min(k, n))})
    lines = ["| Clip | Ground truth | Prediction | |", "|---|---|---|---|"]
    lines += [f"| {clip_ids[i]} | {refs[i]} | {hyps[i]} | {'✓' if refs[i] == hyps[i] else '✗'} |" for i in picks]
    return "\n".join(lines) + "\n"


def naming_section(rows: Sequence[tuple[str, dict[str, float]]], ceiling: float | None) -> str:
    """Markdown: each model's exact match beside its task accuracy (spelling aside), and the
    split's :func:`naming_ceiling` (left out when ``None``).

    Args:
        rows: ``(model folder, metrics from score())`` per model, all on one split.
        ceiling: the split's naming ceiling (fraction), or ``None``.
    """
    lines = ["| Model folder | Exact | Task (spelling aside) |", "|---|---|---|"]
    lines += [f"| {d} | {100 * m['exact_match']:.1f}% | {100 * m['task_acc']:.1f}% |" for d, m in rows]
    text = "\n".join(lines) + "\n"
    if ceiling is not None:
        text += (
            f"\nNaming ceiling: {100 * ceiling:.1f}% exact, for a model that recognises every clip's task and "
            "spells it as the training split most often does (one task, several spellings: take milk, take milk box).\n"
        )
    return text


def model_label(config: dict) -> str:
    """Row name of a model folder's config, e.g. ``Nguyen et al. 2018 LSTM`` (a model that reads
    clip durations: ``... LSTM + duration``; an ensemble: ``... LSTM, ensemble of 3``)."""
    m = config["model"]
    label = f"{ARCH_NAMES.get(m['arch'], m['arch'])} {m['rnn'].upper()}" + (" + duration" if m.get("duration") else "")
    return f"{label}, ensemble of {len(config['members'])}" if "members" in config else label


def main(argv: Sequence[str] | None = None) -> int:
    """``v2c-eval translation``: score model folders on dataset splits; print and write the results table."""
    p = argparse.ArgumentParser(prog="v2c-eval translation", description=__doc__.splitlines()[0])
    p.add_argument("--model", action="append", required=True, type=Path, help="model folder (repeatable)")
    p.add_argument(
        "--dataset",
        required=True,
        type=Path,
        help="IIT-V2C-format dataset folder; its train split gives every split's naming ceiling",
    )
    p.add_argument(
        "--split",
        action="append",
        help="split to score (repeatable; default test): SPLIT of --dataset, or ROOT:SPLIT of another dataset "
        "(e.g. the hard corpus's test split; reported as <ROOT folder name>:SPLIT)",
    )
    p.add_argument("--beam", type=int, default=1, help="beam width (1: greedy)")
    p.add_argument(
        "--no-respell",
        action="store_true",
        help="score the decoder's own spelling, not the model folder's spellings.json respelling",
    )
    p.add_argument("--markdown", type=Path, help="write the tables here")
    p.add_argument("--json", type=Path, help="write every figure here")
    p.add_argument("--examples", type=int, default=6, help="example predictions per split in the Markdown")
    p.add_argument(
        "--confusions",
        type=int,
        default=10,
        help="commonest object and target confusions per split and model in the Markdown",
    )
    p.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    args = p.parse_args(argv)

    import torch

    from v2c_translator.features import FeatureExtractor, cache_split, default_threads
    from v2c_translator.inference import ModelLoadError, Translator
    from v2c_translator.train import split_source, test_key

    torch.set_num_threads(args.threads or default_threads())
    splits = args.split or ["test"]
    try:
        translators = [Translator.load(d) for d in args.model]
        for tr in translators if args.no_respell else ():
            tr.spellings = {}
        if not args.dataset.is_dir():
            raise FileNotFoundError(f"{args.dataset}: no such dataset folder")
        extractors: dict[tuple[str, str], FeatureExtractor] = {}
        results: dict[str, dict[str, dict]] = {}
        predictions: dict[str, dict[str, dict[str, str]]] = {}
        md = [f"# Translation results (beam {args.beam})\n"]
        train_file = args.dataset / "train.txt"
        train_commands = [a.command for a in read_annotations(train_file)] if train_file.is_file() else []
        ceilings: dict[str, float] = {}
        for entry in splits:
            root, name = split_source(str(args.dataset), entry)
            if not Path(root).is_dir():
                raise FileNotFoundError(f"{root}: no such dataset folder")
            split = test_key(entry)  # the table's and the JSON's name: SPLIT or <ROOT name>:SPLIT
            rows, scored = [], []
            for d, tr in zip(args.model, translators, strict=True):
                ext = extractors.setdefault((tr.extractor_name, str(tr.hand_net)), tr.extractor)
                fs = cache_split(Path(root), name, ext, n_frames=tr.n_frames)
                if not fs.clip_ids:
                    raise ValueError(f"{entry}: the split has no clips ({Path(root) / name}.txt)")
                hyps = [t.text for t in tr.translate_clips(fs.features, fs.masks, beam=args.beam, lengths=fs.lengths)]
                m = score(fs.clip_ids, fs.commands, hyps)
                results.setdefault(split, {})[str(d)] = m
                predictions.setdefault(split, {})[str(d)] = dict(zip(fs.clip_ids, hyps, strict=True))
                rows.append((model_label(tr.config), tr.extractor_name, m))
                scored.append((fs, hyps, d))
            table = results_table(rows)
            if train_commands:
                ceilings[split] = naming_ceiling(train_commands, scored[0][0].commands)
            naming = naming_section([(str(d), results[split][str(d)]) for d in args.model], ceilings.get(split))
            print(f"\n## {split}\n\n{table}\n{naming}")
            fs, hyps, d = scored[0]
            md += [
                f"## Split `{split}`\n",
                table,
                naming,
                f"Examples ({d}):\n",
                examples_table(fs.clip_ids, fs.commands, hyps, args.examples),
            ]
            for fs, hyps, d in scored:
                for slot in ("object", "target"):
                    md += [
                        f"\nCommonest {slot} confusions ({d}):\n",
                        confusions_table(slot_confusions(fs.commands, hyps, slot, args.confusions), slot),
                    ]
    except (ModelLoadError, OSError, ValueError) as e:
        print(f"v2c-eval translation: {e}", file=sys.stderr)
        return 1
    if args.markdown:
        args.markdown.write_text("\n".join(md))
    if args.json:
        args.json.write_text(
            json.dumps(
                {"beam": args.beam, "results": results, "naming_ceiling": ceilings, "predictions": predictions},
                indent=2,
            )
            + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
