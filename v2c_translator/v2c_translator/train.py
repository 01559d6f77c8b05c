"""``v2c-train``: train a translator on cached CNN features, select on validation, score on test.

The run folder is a model folder (see :mod:`v2c_translator.inference`) plus ``curves.png``:
``config.json`` (model config, the :class:`TrainConfig` under ``"train"``, dataset and seed),
``vocab.json`` (built from the training split), ``model.pt`` (float16) and ``metrics.json``
(per-epoch history, best epoch, every metric on validation and test splits, and the gap
between validation and test). The model kept is the epoch with the best validation exact
match (ties: lower validation loss); test splits are scored once, after selection, with the
saved weights. Training stops early after ``patience`` epochs without improvement. An unfinished
run keeps its whole training state in ``checkpoint.pt`` (saved after every epoch): ``--resume``
goes on from it and ends with the model an uninterrupted run ends with.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from tqdm import tqdm

from v2c_common.seeding import seed_everything
from v2c_common.vocabulary import Vocabulary
from v2c_translator import checkpoint as ckpt
from v2c_translator.features import EXTRACTORS, FeatureSet
from v2c_translator.models import ARCHS, PAD_ID, RNNS, Captioner, ModelConfig, greedy_decode, sequence_loss
from v2c_translator.schedule import LR_SCHEDULES, check_schedule, scheduler


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (defaults: the paper's settings).

    Attributes:
        dataset: IIT-V2C-format dataset folder.
        out: run folder to write.
        arch, rnn: see :class:`~v2c_translator.models.ModelConfig`.
        extractor: feature extractor (a key of ``features.EXTRACTORS``).
        train_split, val_split: split names (files ``<dataset>/<split>.txt``).
        test_splits: splits scored once after model selection: ``split`` (of ``dataset``) or
            ``ROOT:split`` (another dataset, e.g. the SIM-V2C ``hard`` corpus; reported as ``<name>:split``).
        n_frames: frames per clip.
        hidden, embed, dropout, hand_dropout, center, proj, duration: see :class:`~v2c_translator.models.ModelConfig`
            (its ``cells`` come from the extractor: grid cells, plus the hand window, never centred).
        commonest_spelling: train on each training command respelt the way the training split
            most often spells its task (:func:`~v2c_translator.evaluation.commonest_spellings`).
            SIM-V2C, like IIT-V2C, names one video several ways (``take milk`` / ``take milk
            box``), the spelling drawn apart from what the video shows; learning it is learning
            noise, and exact match is highest for the commonest spelling. Validation (model
            selection) and test are scored against the real commands; the vocabulary is built
            from them too. A command that is no SIM-V2C task is left as it is.
        lr: Adam learning rate. batch_size: clips per step.
        lr_schedule: ``"constant"`` (the paper's), or ``"cosine"``: the rate falls along a half
            cosine from ``lr`` to zero at the last step of ``max_epochs`` (see
            :mod:`~v2c_translator.schedule`; an early stop ends the run part way down).
        max_epochs, patience: epoch budget and early-stopping patience (epochs).
        max_words: longest command, EOC included.
        grad_clip: gradient-norm clip (0: off).
        seed: seeds parameters, batching order and everything else.
        threads: torch CPU threads.
        hand_net: the tuned hand network file (``v2c-hand-tune``) of a ``-handtuned`` extractor
            (copied into the run folder); empty for the others.
    """

    dataset: str
    out: str
    arch: str = "paper"
    rnn: str = "lstm"
    extractor: str = "efficientnet-lite0"
    train_split: str = "train"
    val_split: str = "val"
    test_splits: tuple[str, ...] = ("test",)
    n_frames: int = 30
    hidden: int = 512
    embed: int = 512
    dropout: float = 0.0
    hand_dropout: float = 0.0
    center: bool = False
    proj: int = 0
    duration: bool = False
    commonest_spelling: bool = False
    lr: float = 1e-4
    lr_schedule: str = "constant"
    batch_size: int = 16
    max_epochs: int = 100
    patience: int = 10
    max_words: int = 30
    grad_clip: float = 5.0
    seed: int = 0
    threads: int = 1
    hand_net: str = ""

    def __post_init__(self) -> None:
        if self.arch not in ARCHS or self.rnn not in RNNS or self.extractor not in EXTRACTORS:
            raise ValueError(f"bad arch/rnn/extractor: {self.arch!r} {self.rnn!r} {self.extractor!r}")
        if EXTRACTORS[self.extractor].tuned != bool(self.hand_net):
            raise ValueError(
                f"extractor {self.extractor!r} and hand_net {self.hand_net!r}: a -handtuned extractor needs one, the others none"
            )
        check_schedule(self.lr_schedule)
        if min(self.lr, self.batch_size, self.max_epochs, self.patience, self.threads) <= 0:
            raise ValueError("lr, batch_size, max_epochs, patience and threads must be positive")


def encode_targets(vocab: Vocabulary, commands: Sequence[str], max_words: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Teacher-forcing tensors: ``(inputs, targets)`` each ``(N, L)`` int64, PAD-padded.

    ``targets`` are the word ids then EOC (at most ``max_words`` ids); ``inputs`` are BOS then
    the targets shifted right.
    """
    ids = [vocab.encode(c, max_len=max_words) for c in commands]
    length = max(len(i) for i in ids)
    targets = torch.full((len(ids), length), PAD_ID, dtype=torch.long)
    inputs = torch.full((len(ids), length), PAD_ID, dtype=torch.long)
    for row, seq in enumerate(ids):
        targets[row, : len(seq)] = torch.tensor(seq)
        inputs[row, : len(seq)] = torch.tensor([vocab.bos_id, *seq[:-1]])
    return inputs, targets


@dataclass
class Epoch:
    """One epoch's figures: mean train loss, validation loss and exact match, seconds."""

    epoch: int
    train_loss: float
    val_loss: float
    val_exact: float
    seconds: float


def evaluate_loss_and_exact(
    model: Captioner, vocab: Vocabulary, data: FeatureSet, batch_size: int = 64
) -> tuple[float, float]:
    """Masked loss (per real token) and greedy exact-match fraction of ``model`` on ``data``."""
    model.eval()
    loss_sum = tokens = exact = 0.0
    with torch.inference_mode():
        for i in range(0, len(data.clip_ids), batch_size):
            f = torch.from_numpy(data.features[i : i + batch_size]).float()
            m = torch.from_numpy(data.masks[i : i + batch_size])
            n = None if data.lengths is None else torch.from_numpy(data.lengths[i : i + batch_size])
            cmds = data.commands[i : i + batch_size]
            x, y = encode_targets(vocab, cmds, model.cfg.max_words)
            tm = y != PAD_ID
            loss_sum += float(sequence_loss(model(f, m, x, n), y, tm)) * int(tm.sum())
            tokens += int(tm.sum())
            pred, _ = greedy_decode(model, f, m, lengths=n)
            exact += sum(vocab.decode(p.tolist()) == c for p, c in zip(pred, cmds, strict=True))
    return loss_sum / tokens, exact / len(data.clip_ids)


def fit(
    model_cfg: ModelConfig,
    vocab: Vocabulary,
    train: FeatureSet,
    val: FeatureSet,
    lr: float = 1e-4,
    lr_schedule: str = "constant",
    batch_size: int = 16,
    max_epochs: int = 100,
    patience: int = 10,
    grad_clip: float = 5.0,
    seed: int = 0,
    progress: bool = True,
    checkpoint: Path | None = None,
    run_key: dict | None = None,
) -> tuple[Captioner, list[Epoch], int]:
    """Train a :class:`Captioner` with Adam and masked cross-entropy; keep the best validation epoch.

    Args:
        lr_schedule: see :class:`TrainConfig` (the schedule spans ``max_epochs``).
        checkpoint: if given, the whole training state is saved there after every epoch, and a
            run whose file is already there continues from its last epoch: the result is the
            same as an uninterrupted run's (the weights bit for bit on the same thread count).
        run_key: what the run depends on (JSON-able), stored in the checkpoint; resuming a
            checkpoint whose key differs is a :class:`ValueError` naming the entries that differ.

    Returns:
        ``(model with the best epoch's weights, history, best epoch)`` (epochs count from 1).
    """
    seed_everything(seed)
    model = Captioner(model_cfg)
    opt = torch.optim.Adam(model.parameters(), lr=lr, fused=True)
    sched = scheduler(opt, lr_schedule, max_epochs * math.ceil(len(train.clip_ids) / batch_size))
    gen = torch.Generator().manual_seed(seed)
    feats, masks = torch.from_numpy(train.features), torch.from_numpy(train.masks)
    lengths = None if train.lengths is None else torch.from_numpy(train.lengths)
    inputs, targets = encode_targets(vocab, train.commands, model_cfg.max_words)
    history: list[Epoch] = []
    best_key, best_state, best_epoch, stale = None, None, 0, 0
    key = {"model": asdict(model_cfg), "vocab": vocab.words, "clips": list(train.clip_ids)}
    key |= {"fit": {"lr": lr, "batch_size": batch_size, "max_epochs": max_epochs, "patience": patience}}
    key["fit"] |= {"grad_clip": grad_clip, "seed": seed, "lr_schedule": lr_schedule}
    key |= run_key or {}
    if checkpoint is not None and checkpoint.is_file():
        state = ckpt.load(checkpoint, key)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        gen.set_state(state["batch_rng"])
        torch.set_rng_state(state["torch_rng"])
        history = [Epoch(**h) for h in state["history"]]
        best_key, best_state, best_epoch, stale = (state[k] for k in ("best_key", "best_state", "best_epoch", "stale"))
    start = len(history) + 1 if stale < patience else max_epochs + 1  # a stopped run has nothing left
    bar = tqdm(
        range(start, max_epochs + 1), desc=f"train {model_cfg.arch}-{model_cfg.rnn}", unit="epoch",
        disable=not progress, initial=len(history), total=max_epochs,
    )  # fmt: skip
    for epoch in bar:
        t0 = time.perf_counter()
        model.train()
        order = torch.randperm(len(train.clip_ids), generator=gen)
        total = 0.0
        for i in range(0, len(order), batch_size):
            idx = order[i : i + batch_size]
            y = targets[idx]
            length = int((y != PAD_ID).sum(1).max())
            y, x = y[:, :length], inputs[idx, :length]
            n = None if lengths is None else lengths[idx]
            loss = sequence_loss(model(feats[idx].float(), masks[idx], x, n), y, y != PAD_ID)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(model.parameters(), grad_clip)
            opt.step()
            sched.step()
            total += loss.item() * len(idx)
        val_loss, val_exact = evaluate_loss_and_exact(model, vocab, val)
        history.append(Epoch(epoch, total / len(order), val_loss, val_exact, time.perf_counter() - t0))
        bar.set_postfix(loss=f"{total / len(order):.3f}", val_loss=f"{val_loss:.3f}", val_exact=f"{val_exact:.3f}")
        score = (val_exact, -val_loss)
        if best_key is None or score > best_key:
            best_key, best_epoch, stale = score, epoch, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            stale += 1
        if checkpoint is not None:
            ckpt.save(
                checkpoint, key, model=model.state_dict(), optimizer=opt.state_dict(), scheduler=sched.state_dict(),
                batch_rng=gen.get_state(),
                torch_rng=torch.get_rng_state(), history=[asdict(h) for h in history], best_key=best_key,
                best_state=best_state, best_epoch=best_epoch, stale=stale,
            )  # fmt: skip
        if stale >= patience:
            break
    model.load_state_dict(best_state)
    return model.eval(), history, best_epoch


CHECKPOINT = "checkpoint.pt"
"""The file in a run folder that holds an unfinished run's state (removed when the run finishes)."""


def plot_curves(runs: Sequence[tuple[str, Sequence[Epoch], int]], path: Path, title: str = "") -> None:
    """Loss (train dashed, validation solid) and validation exact match per epoch of one or more
    runs, to a PNG. ``runs``: ``(label, history, kept epoch)`` each; a dotted line marks the kept
    epoch of each run, in its colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 3.8))
    for k, (label, history, best) in enumerate(runs):
        ep, c, name = [h.epoch for h in history], f"C{k}", f"{label} " if label else ""
        a.plot(ep, [h.train_loss for h in history], color=c, ls="--", label=f"{name}train")
        a.plot(ep, [h.val_loss for h in history], color=c, label=f"{name}validation")
        b.plot(ep, [100 * h.val_exact for h in history], color=c, marker=".", label=label or None)
        for ax in (a, b):
            ax.axvline(best, color=c, ls=":")
    a.set(xlabel="epoch", ylabel="masked cross-entropy per word (nats)", yscale="log", title="loss")
    a.legend(fontsize="small")
    b.set(xlabel="epoch", ylabel="validation exact match (%)", title="validation exact match (dotted: epoch kept)")
    if any(label for label, _, _ in runs):
        b.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(cfg: TrainConfig, progress: bool = True, resume: bool = False) -> dict:
    """Extract/cache features, train, select on validation, save the run folder, score val and test.

    The training state is saved to ``<out>/checkpoint.pt`` after every epoch and removed when the
    run is done; ``resume`` continues an unfinished run from it (the same config, except
    ``threads``), giving the model an uninterrupted run gives.

    Raises:
        ValueError: ``out`` holds an unfinished run and ``resume`` is false, or its checkpoint was
            saved by a different config.

    Returns:
        The metrics written to ``metrics.json``.
    """
    from v2c_translator.features import FeatureExtractor, cache_split
    from v2c_translator.inference import HAND_NET, save_model, save_spellings

    out = Path(cfg.out)
    checkpoint = out / CHECKPOINT
    ckpt.refuse_leftover(checkpoint, resume)
    run_key = {"train": {k: v for k, v in asdict(cfg).items() if k not in ("out", "threads")}}
    if resume and checkpoint.is_file():
        ckpt.load(checkpoint, run_key, partial=True)  # a wrong config is refused before the features load
    if resume:
        done = f"from {checkpoint}" if checkpoint.is_file() else f"from the start (no {checkpoint})"
        print(f"v2c-train: resuming {done}", file=sys.stderr)
    torch.set_num_threads(cfg.threads)
    seed_everything(cfg.seed)
    ext = FeatureExtractor(cfg.extractor, hand_net=cfg.hand_net or None)
    sources = {s: (cfg.dataset, s) for s in (cfg.train_split, cfg.val_split)}
    sources |= {test_key(t): split_source(cfg.dataset, t) for t in cfg.test_splits}
    splits = {k: cache_split(root, s, ext, cfg.n_frames, progress=progress) for k, (root, s) in sources.items()}
    vocab = Vocabulary.build(splits[cfg.train_split].commands)
    train_commands = splits[cfg.train_split].commands
    if cfg.commonest_spelling:
        from v2c_translator.evaluation import commonest_spellings

        train_set = splits[cfg.train_split]
        splits[cfg.train_split] = dataclasses.replace(train_set, commands=commonest_spellings(train_set.commands))
    model_cfg = ModelConfig(
        vocab_size=len(vocab), arch=cfg.arch, rnn=cfg.rnn, feature_dim=EXTRACTORS[cfg.extractor].dim, hidden=cfg.hidden,
        embed=cfg.embed, n_frames=cfg.n_frames, max_words=cfg.max_words, dropout=cfg.dropout, center=cfg.center,
        cells=EXTRACTORS[cfg.extractor].cells, proj=cfg.proj, uncentred=1 if EXTRACTORS[cfg.extractor].hand else 0,
        hand_dropout=cfg.hand_dropout, duration=cfg.duration,
    )  # fmt: skip
    model, history, best = fit(
        model_cfg, vocab, splits[cfg.train_split], splits[cfg.val_split], lr=cfg.lr, lr_schedule=cfg.lr_schedule,
        batch_size=cfg.batch_size,
        max_epochs=cfg.max_epochs, patience=cfg.patience, grad_clip=cfg.grad_clip, seed=cfg.seed, progress=progress,
        checkpoint=checkpoint, run_key=run_key,
    )  # fmt: skip
    extra = {"train": asdict(cfg), "dataset": _dataset_info(Path(cfg.dataset)), "seed": cfg.seed, "trained": True}
    save_model(out, model, vocab, cfg.extractor, extra=extra)
    save_spellings(out, train_commands, f"{Path(cfg.dataset).name} {cfg.train_split}")
    if cfg.hand_net:
        shutil.copyfile(cfg.hand_net, out / HAND_NET)
    metrics: dict = {"best_epoch": best, "epochs": len(history), "history": [asdict(h) for h in history]}
    metrics |= score_splits(out, splits, cfg.val_split, [test_key(t) for t in cfg.test_splits])
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    plot_curves([("", history, best)], out / "curves.png")
    checkpoint.unlink(missing_ok=True)
    return metrics


def score_splits(model_dir: Path, splits: dict[str, FeatureSet], val_split: str, tests: Sequence[str]) -> dict:
    """Greedy-decode the saved model folder (float16 weights, as it will be used) on the
    validation and test splits: every metric per split, and the validation-minus-test gaps."""
    from v2c_translator.evaluation import score
    from v2c_translator.inference import Translator

    tr = Translator.load(model_dir)
    metrics: dict = {}
    for name in (val_split, *tests):
        fs = splits[name]
        hyps = [t.text for t in tr.translate_clips(fs.features, fs.masks, lengths=fs.lengths)]
        metrics[name] = score(fs.clip_ids, fs.commands, hyps)
    for s in tests:
        metrics[f"gap_{val_split}_minus_{s}"] = {
            k: metrics[val_split][k] - metrics[s][k] for k in metrics[s] if k != "clips"
        }
    return metrics


def _print_scores(metrics: dict, splits: Sequence[str]) -> None:
    for split in splits:
        m = metrics[split]
        print(
            f"{split}: BLEU_4 {m['BLEU_4']:.3f}  METEOR {m['METEOR']:.3f}  CIDEr {m['CIDEr']:.3f}  exact {100 * m['exact_match']:.1f}%"
        )


def ensemble_main(argv: Sequence[str] | None = None) -> int:
    """``v2c-ensemble``: join trained runs into one ensemble model folder and score it on a dataset.

    The dataset is the first run's unless ``--dataset`` names another; the scores go to the folder's
    ``metrics.json``."""
    p = argparse.ArgumentParser(prog="v2c-ensemble", description=ensemble_main.__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="trained model folders (same extractor and vocabulary)")
    p.add_argument("--out", required=True, type=Path, help="ensemble folder to write")
    p.add_argument("--dataset", help="dataset folder to score on (default: the first run's)")
    p.add_argument("--val-split", default="val", help="split the ensemble is scored on as validation")
    p.add_argument("--test-splits", nargs="+", help="default: the first run's test splits")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    from v2c_translator.features import FeatureExtractor, cache_split
    from v2c_translator.inference import HAND_NET, ModelLoadError, save_ensemble

    torch.set_num_threads(args.threads)
    try:
        first = json.loads((args.runs[0] / "config.json").read_text()).get("train")
        if not first:
            raise ValueError(f"{args.runs[0]}: not a v2c-train run (no 'train' entry in config.json)")
        chosen = {"val_split": args.val_split, "test_splits": tuple(args.test_splits or first["test_splits"])}
        cfg = TrainConfig(**(first | chosen | ({"dataset": args.dataset} if args.dataset else {})))
        out = save_ensemble(args.out, args.runs)
        ext = FeatureExtractor(cfg.extractor, hand_net=out / HAND_NET if cfg.hand_net else None)
        sources = {cfg.val_split: (cfg.dataset, cfg.val_split)}
        sources |= {test_key(t): split_source(cfg.dataset, t) for t in cfg.test_splits}
        splits = {k: cache_split(r, s, ext, cfg.n_frames, progress=not args.quiet) for k, (r, s) in sources.items()}
        tests = [test_key(t) for t in cfg.test_splits]
        metrics = {"members": [r.name for r in args.runs]} | score_splits(out, splits, cfg.val_split, tests)
    except (ModelLoadError, OSError, ValueError, TypeError) as e:
        print(f"v2c-ensemble: {e}", file=sys.stderr)
        return 1
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    curves = [_run_curves(r) for r in args.runs]
    if all(curves):
        plot_curves(curves, out / "curves.png", title=f"the ensemble's {len(curves)} members (v2c-train runs)")
    _print_scores(metrics, [cfg.val_split, *tests])
    print(f"ensemble of {len(args.runs)}: {out}")
    return 0


def _run_curves(run: Path) -> tuple[str, list[Epoch], int] | None:
    """``(label, history, kept epoch)`` of a v2c-train run folder (label ``hidden 256, seed 0``),
    None if it has no history."""
    try:
        metrics = json.loads((run / "metrics.json").read_text())
        train = json.loads((run / "config.json").read_text())["train"]
        return (
            f"hidden {train['hidden']}, seed {train['seed']}",
            [Epoch(**h) for h in metrics["history"]],
            int(metrics["best_epoch"]),
        )
    except (OSError, KeyError, TypeError, ValueError):
        return None


def split_source(dataset: str, entry: str) -> tuple[str, str]:
    """``split`` → ``(dataset, split)``; ``ROOT:split`` → ``(ROOT, split)``."""
    root, _, split = entry.rpartition(":")
    return (root or dataset), split


def test_key(entry: str) -> str:
    """The metrics name of a ``test_splits`` entry: ``split`` or ``<dataset folder name>:split``."""
    root, _, split = entry.rpartition(":")
    return f"{Path(root).name}:{split}" if root else split


DATASET_INFO_FILES: tuple[str, ...] = ("generation.json", "settings.json", "dataset.json")
"""Files of a dataset folder copied into a run's config when present: SIM-V2C's generation
summary and settings (seed, generator config), and a free-form ``dataset.json`` description."""


def _dataset_info(root: Path) -> dict:
    """What identifies the training data: folder name and the :data:`DATASET_INFO_FILES` present."""
    info: dict = {"name": root.resolve().name}
    for name in DATASET_INFO_FILES:
        if (root / name).is_file():
            info[name.removesuffix(".json")] = json.loads((root / name).read_text())
    return info


def _parse_bool(text: str) -> bool:
    if text.lower() not in ("true", "false", "1", "0", "yes", "no"):
        raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")
    return text.lower() in ("true", "1", "yes")


def main(argv: Sequence[str] | None = None) -> int:
    """``v2c-train``: flags override ``--config`` (a run's config.json or a TrainConfig JSON)."""
    p = argparse.ArgumentParser(prog="v2c-train", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help="a run's config.json (its 'train' entry) or a TrainConfig JSON")
    p.add_argument(
        "--member", type=int, help="with an ensemble's config.json: train this member (0-based) as it was trained"
    )
    for f in dataclasses.fields(TrainConfig):
        flag = "--" + f.name.replace("_", "-")
        if f.name == "test_splits":
            p.add_argument(flag, nargs="+", help="test split names (default test)")
        elif f.name in ("arch", "rnn", "extractor", "lr_schedule"):
            choices = {"arch": ARCHS, "rnn": RNNS, "extractor": tuple(EXTRACTORS), "lr_schedule": LR_SCHEDULES}
            p.add_argument(flag, choices=choices[f.name])
        elif isinstance(f.default, bool):
            p.add_argument(flag, type=_parse_bool, metavar="{true,false}")
        else:
            p.add_argument(flag, type=type(f.default) if f.default is not dataclasses.MISSING else str)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument(
        "--resume", action="store_true",
        help=f"go on with an unfinished run in --out from its {CHECKPOINT} (saved after every epoch; same config)",
    )  # fmt: skip
    args = p.parse_args(argv)
    values: dict = {}
    try:
        if args.config:
            data = json.loads(args.config.read_text())
            if "members" in data:
                if args.member is None or not 0 <= args.member < len(data["members"]):
                    raise ValueError(
                        f"{args.config} is an ensemble of {len(data['members'])}: pick one with --member K"
                    )
                data = data["members"][args.member]
            values = dict(data.get("train", data))
            from v2c_translator.inference import HAND_NET

            kept = args.config.parent / HAND_NET  # a model folder carries the tuned hand network it was trained with
            if values.get("hand_net") and not Path(values["hand_net"]).is_file() and kept.is_file():
                values["hand_net"] = str(kept)
        values |= {
            f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig) if getattr(args, f.name) is not None
        }
        if "test_splits" in values:
            values["test_splits"] = tuple(values["test_splits"])
        cfg = TrainConfig(**values)
        metrics = run(cfg, progress=not args.quiet, resume=args.resume)
    except TypeError as e:
        print(f"v2c-train: bad configuration ({e}); need at least --dataset and --out", file=sys.stderr)
        return 2
    except (OSError, ValueError) as e:
        print(f"v2c-train: {e}", file=sys.stderr)
        return 1
    _print_scores(metrics, [cfg.val_split, *map(test_key, cfg.test_splits)])
    print(f"best epoch {metrics['best_epoch']} of {metrics['epochs']}; run folder {cfg.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
