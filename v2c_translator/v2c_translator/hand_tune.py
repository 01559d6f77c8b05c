"""The object-tuned hand window: the EfficientNet-Lite's last blocks fine-tuned to name the object.

ImageNet features of the 104-px hand window (:mod:`v2c_translator.hand_crop`) name the clip's
object poorly: a linear probe on them scores ~30 % on SIM-V2C's validation objects, the trained
translator ~45 % (1,800-clip corpus). Here the network's first ``frozen_blocks`` blocks stay as
pretrained and the rest (blocks ``frozen_blocks..``, the head convolution and its batch norm,
whose statistics stay frozen) is trained on the training split's hand windows to name the
command's object words: each frame's window goes through the network and is pooled globally
(the hand cell of the ``-hand`` extractors), an attention over the clip's frames pools those, and
a linear layer names the object. The epoch with the best validation object accuracy is kept.
The ``-handtuned`` extractors (:mod:`v2c_translator.features`) then run the hand window through
the tuned network, so the translator trained on their features reads an object-aware hand cell.

The pretrained front is run once per clip (its maps are kept in memory as float16: 7,168 values
a frame for Lite0 at 128 px, 0.43 MB a clip); each step trains on ``frames`` frames drawn at random
from each of ``batch_size`` clips. ``v2c-hand-tune DATASET --out FILE`` writes the tuned part's
weights with the object classes, the config and the per-epoch history.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import pickle
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from v2c_common.language import CommandParseError, parse
from v2c_common.seeding import seed_everything
from v2c_translator import checkpoint as ckpt
from v2c_translator.schedule import check_schedule, scheduler

FORMAT = "v2c-hand-tune/1"


@dataclass(frozen=True)
class HandTuneConfig:
    """One fine-tuning run.

    Attributes:
        dataset: IIT-V2C-format dataset folder.
        out: the weights file to write (``.pt``).
        backbone: the hand extractor's network (``efficientnet-lite0/1/2``).
        frozen_blocks: blocks left as pretrained (Lite0 has 16; 11 keeps everything up to the
            stride-16 stage).
        train_split, val_split: split names.
        n_frames: frames sampled per clip (as for the features).
        frames: frames per clip in a training step.
        batch_size: clips per step.
        lr: Adam learning rate of the tuned blocks; head_lr: of the attention and classifier.
        lr_schedule: ``"constant"``, or ``"cosine"``: both rates fall along a half cosine, step
            by step, from their value at the first step to 0 after ``max_epochs`` epochs.
        dropout: on the pooled clip feature before the classifier.
        max_epochs, patience: epoch budget and early stopping on validation object accuracy.
        seed: seeds the classifier's initialisation, the batching and the frame draws.
        threads: torch CPU threads.
    """

    dataset: str
    out: str
    backbone: str = "efficientnet-lite0"
    frozen_blocks: int = 11
    train_split: str = "train"
    val_split: str = "val"
    n_frames: int = 30
    frames: int = 10
    batch_size: int = 16
    lr: float = 1e-4
    head_lr: float = 1e-3
    lr_schedule: str = "constant"
    dropout: float = 0.5
    max_epochs: int = 7
    patience: int = 2
    seed: int = 0
    threads: int = 1

    def __post_init__(self) -> None:
        if min(self.frames, self.batch_size, self.max_epochs, self.patience, self.threads, self.n_frames) <= 0:
            raise ValueError("frames, batch_size, max_epochs, patience, threads and n_frames must be positive")
        if self.frozen_blocks < 0 or min(self.lr, self.head_lr) <= 0 or not 0 <= self.dropout < 1:
            raise ValueError("frozen_blocks >= 0, lr and head_lr > 0, dropout in [0, 1)")
        check_schedule(self.lr_schedule)


def object_label(command: str) -> str:
    """The object words of a command (``"milk box"``), or a label's words (``"garbage"``)."""
    try:
        c = parse(command)
    except CommandParseError:
        return command.strip()
    return c.object_name or " ".join(c.label)


class HandTail(nn.Module):
    """The tuned part of the network: blocks ``frozen_blocks..``, the head convolution, its batch
    norm and activation, then global pooling: front maps ``(B, C, h, w)`` → ``(B, 1280)``."""

    def __init__(self, net: nn.Module, frozen_blocks: int):
        super().__init__()
        if not 0 <= frozen_blocks < len(net._blocks):
            raise ValueError(f"frozen_blocks must be in 0..{len(net._blocks) - 1}, got {frozen_blocks}")
        self.blocks = nn.ModuleList(copy.deepcopy(list(net._blocks[frozen_blocks:])))
        self.conv_head = copy.deepcopy(net._conv_head)
        self.bn1 = copy.deepcopy(net._bn1)
        self.act = copy.deepcopy(net._swish)

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        for block in self.blocks:
            maps = block(maps)
        return self.act(self.bn1(self.conv_head(maps))).mean(dim=(2, 3))


def front(net: nn.Module, x: torch.Tensor, frozen_blocks: int) -> torch.Tensor:
    """Network input ``(B, 3, S, S)`` → the maps after the stem and the first ``frozen_blocks`` blocks."""
    h = net._swish(net._bn0(net._conv_stem(x)))
    for block in net._blocks[:frozen_blocks]:
        h = block(h)
    return h


class ObjectProbe(nn.Module):
    """:class:`HandTail` per frame, attention pooling over a clip's real frames, a linear classifier."""

    def __init__(self, tail: HandTail, classes: int, dropout: float):
        super().__init__()
        self.tail = tail
        self.att = nn.Linear(1280, 1)
        self.dropout = nn.Dropout(dropout)
        self.cls = nn.Linear(1280, classes)

    def forward(self, maps: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """Front maps ``(B, T, C, h, w)`` and mask ``(B, T)`` → object logits ``(B, classes)``."""
        b, t = mask.shape
        f = self.tail(maps.flatten(0, 1)).view(b, t, -1)
        w = self.att(f).squeeze(-1).masked_fill(~mask, float("-inf")).softmax(1)
        return self.cls(self.dropout((w[..., None] * f).sum(1)))

    def train(self, mode: bool = True) -> ObjectProbe:
        """As ``nn.Module.train``, but the tail's batch norms always use their pretrained statistics."""
        super().train(mode)
        for m in self.tail.modules():
            if isinstance(m, nn.BatchNorm2d):
                m.eval()
        return self


def _pretrained(backbone: str) -> nn.Module:
    """The backbone's ImageNet weights, batch norms unfused (to be fine-tuned), eval mode."""
    from v2c_translator.features import load_backbone

    return load_backbone(backbone, fuse=False)


@torch.inference_mode()
def split_maps(
    net: nn.Module, root: str | Path, split: str, cfg: HandTuneConfig, progress: bool = True
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Every clip's hand windows (tracked as the ``-hand`` extractors track them) through the
    frozen front: ``(N, n, C, h, w)`` float16 maps, ``(N, n)`` bool mask, the N object labels."""
    from v2c_translator.dataset.loader import IITV2CDataset, sample_clip
    from v2c_translator.features import HAND_INPUT, IMAGENET_MEAN, IMAGENET_STD
    from v2c_translator.hand_crop import crop, hand_boxes

    mean, std = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    ds = IITV2CDataset(root, split, n_frames=cfg.n_frames)
    maps: np.ndarray | None = None
    masks = np.zeros((len(ds), cfg.n_frames), dtype=bool)
    for i in tqdm(range(len(ds)), desc=f"hand windows {split}", unit="clip", disable=not progress):
        raw = ds.clip_frames(i)
        frames, masks[i], picked = sample_clip(raw, cfg.n_frames)
        windows = crop(frames[: len(picked)], hand_boxes(raw)[picked], HAND_INPUT)
        x = (torch.from_numpy(windows).permute(0, 3, 1, 2).float() / 255.0 - mean) / std
        h = front(net, x, cfg.frozen_blocks).numpy()
        if maps is None:
            maps = np.zeros((len(ds), cfg.n_frames, *h.shape[1:]), dtype=np.float16)
        maps[i, : len(h)] = h
    if maps is None:
        raise ValueError(f"{root}: split {split!r} has no clips")
    return maps, masks, [object_label(a.command) for a in ds.annotations]


def accuracy(probe: ObjectProbe, maps: np.ndarray, masks: np.ndarray, labels: Sequence[int]) -> float:
    """Clip-level object accuracy (every real frame of each clip), in [0, 1]."""
    probe.eval()
    right = 0
    with torch.inference_mode():
        for i in range(0, len(labels), 16):
            logits = probe(torch.from_numpy(maps[i : i + 16]).float(), torch.from_numpy(masks[i : i + 16]))
            right += int((logits.argmax(1) == torch.tensor(labels[i : i + 16])).sum())
    return right / max(1, len(labels))


def checkpoint_path(out: str | Path) -> Path:
    """Where :func:`tune` keeps an unfinished run's state: ``hand.pt`` → ``hand.checkpoint.pt``."""
    return Path(out).with_suffix(".checkpoint.pt")


def tune(cfg: HandTuneConfig, progress: bool = True, resume: bool = False) -> dict:
    """Fine-tune, keep the best validation epoch, write ``cfg.out``.

    The training state is saved to :func:`checkpoint_path` after every epoch and removed when the
    file is written; ``resume`` goes on from it (the same config, except ``threads``; the frozen
    front's maps are computed again), ending with the network an uninterrupted run ends with.

    Raises:
        ValueError: an unfinished run's checkpoint is there and ``resume`` is false, or it was
            saved by a different config.

    Returns:
        The record written (without the weights): classes, best epoch, history, config.
    """
    saved = checkpoint_path(cfg.out)
    ckpt.refuse_leftover(saved, resume)
    config_key = {"config": {k: v for k, v in asdict(cfg).items() if k not in ("out", "threads")}}
    if resume and saved.is_file():
        ckpt.load(saved, config_key, partial=True)  # a wrong config is refused before the maps are computed
    if resume:
        print(
            f"v2c-hand-tune: resuming {f'from {saved}' if saved.is_file() else f'from the start (no {saved})'}",
            file=sys.stderr,
        )
    torch.set_num_threads(cfg.threads)
    rng = seed_everything(cfg.seed)
    net = _pretrained(cfg.backbone)
    tr_maps, tr_masks, tr_names = split_maps(net, cfg.dataset, cfg.train_split, cfg, progress)
    va_maps, va_masks, va_names = split_maps(net, cfg.dataset, cfg.val_split, cfg, progress)
    classes = sorted(set(tr_names))
    index = {c: i for i, c in enumerate(classes)}
    y_tr = [index[c] for c in tr_names]
    y_va = [index.get(c, -1) for c in va_names]  # an object unseen in training is always wrong
    probe = ObjectProbe(HandTail(net, cfg.frozen_blocks), len(classes), cfg.dropout)
    opt = torch.optim.Adam(
        [
            {"params": probe.tail.parameters(), "lr": cfg.lr},
            {"params": [*probe.att.parameters(), *probe.cls.parameters()], "lr": cfg.head_lr},
        ]
    )
    steps = cfg.max_epochs * math.ceil(len(y_tr) / cfg.batch_size)
    sched = scheduler(opt, cfg.lr_schedule, steps)
    history: list[dict] = []
    best, best_state, bad = -1.0, None, 0
    key = config_key | {"classes": classes}
    if resume and saved.is_file():
        state = ckpt.load(saved, key)
        probe.load_state_dict(state["probe"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        rng.bit_generator.state = json.loads(state["numpy_rng"])
        torch.set_rng_state(state["torch_rng"])
        history, best, best_state, bad = (state[k] for k in ("history", "best", "best_state", "bad"))
    first = len(history) if bad < cfg.patience else cfg.max_epochs  # a stopped run has nothing left
    bar = tqdm(
        range(first, cfg.max_epochs), desc="hand tune", unit="epoch", disable=not progress, initial=len(history),
        total=cfg.max_epochs,
    )  # fmt: skip
    for epoch in bar:
        t0, total = time.perf_counter(), 0.0
        probe.train()
        order = rng.permutation(len(y_tr))
        for s in range(0, len(order), cfg.batch_size):
            rows = order[s : s + cfg.batch_size]
            x = np.zeros((len(rows), cfg.frames, *tr_maps.shape[2:]), dtype=np.float32)
            m = np.zeros((len(rows), cfg.frames), dtype=bool)
            for j, r in enumerate(rows):
                real = np.flatnonzero(tr_masks[r])
                pick = np.sort(rng.choice(real, min(cfg.frames, len(real)), replace=False))
                x[j, : len(pick)], m[j, : len(pick)] = tr_maps[r, pick], True
            loss = nn.functional.cross_entropy(
                probe(torch.from_numpy(x), torch.from_numpy(m)), torch.tensor([y_tr[r] for r in rows])
            )
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(rows)
        acc = accuracy(probe, va_maps, va_masks, y_va)
        history.append(
            {
                "epoch": epoch + 1,
                "train_loss": total / len(y_tr),
                "val_object_acc": acc,
                "lr": opt.param_groups[0]["lr"],
                "seconds": time.perf_counter() - t0,
            }
        )
        bar.set_postfix(loss=f"{total / len(y_tr):.3f}", val_object=f"{acc:.3f}")
        if acc > best:
            best, best_state, bad = acc, copy.deepcopy(probe.tail.state_dict()), 0
        else:
            bad += 1
        ckpt.save(
            saved, key, probe=probe.state_dict(), optimizer=opt.state_dict(), scheduler=sched.state_dict(),
            torch_rng=torch.get_rng_state(), numpy_rng=json.dumps(rng.bit_generator.state), history=history,
            best=best, best_state=best_state, bad=bad,
        )  # fmt: skip
        if bad >= cfg.patience:
            break
    best_epoch = max(history, key=lambda h: (h["val_object_acc"], -h["epoch"]))["epoch"]
    record = {
        "format": FORMAT, "config": asdict(cfg), "classes": classes, "best_epoch": best_epoch,
        "val_object_acc": best, "history": history,
    }  # fmt: skip
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tail = {k: v.half() if v.is_floating_point() else v for k, v in best_state.items()}  # type: ignore[union-attr]
    torch.save(record | {"tail": tail}, out)
    saved.unlink(missing_ok=True)
    return record


def write_untuned(path: str | Path, backbone: str = "efficientnet-lite0", frozen_blocks: int = 11) -> Path:
    """Write a tuned-network file whose "tuned" part is still the pretrained one (float32): a
    ``-handtuned`` extractor given it computes the ``-hand`` extractor's features, at the cost of a
    tuned one (benchmarks, tests). Returns ``path``."""
    cfg = {"backbone": backbone, "frozen_blocks": frozen_blocks}
    tail = HandTail(_pretrained(backbone), frozen_blocks).state_dict()
    torch.save({"format": FORMAT, "config": cfg, "tail": tail}, path)
    return Path(path)


class HandNetError(ValueError):
    """A tuned hand network file cannot be used; the message says why."""


def load_hand_net(path: str | Path, backbone: str) -> nn.Module:
    """The pretrained ``backbone`` with its last blocks replaced by the tuned ones of ``path``
    (written by :func:`tune`), batch norms fused, eval mode: what the ``-handtuned`` extractors run
    the hand window through.

    Raises:
        HandNetError: missing or unreadable file, another backbone, or weights that do not fit.
    """
    from v2c_translator.features import _fuse_batchnorm

    p = Path(path)
    if not p.is_file():
        raise HandNetError(f"{p}: no such tuned hand network (write one with v2c-hand-tune)")
    try:
        record = torch.load(p, map_location="cpu", weights_only=True)
        if record.get("format") != FORMAT:
            raise HandNetError(f"{p}: not a {FORMAT} file")
        cfg = record["config"]
        if cfg["backbone"] != backbone:
            raise HandNetError(f"{p}: tuned on {cfg['backbone']}, not {backbone}")
        net = _pretrained(backbone)
        tail = HandTail(net, cfg["frozen_blocks"])
        tail.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in record["tail"].items()})
    except HandNetError:
        raise
    except (OSError, RuntimeError, KeyError, TypeError, AttributeError, pickle.UnpicklingError) as e:
        raise HandNetError(f"{p}: corrupt or incompatible ({str(e).splitlines()[0][:200]})") from e
    f = cfg["frozen_blocks"]
    net._blocks = nn.ModuleList([*net._blocks[:f], *tail.blocks])
    net._conv_head, net._bn1 = tail.conv_head, tail.bn1
    return _fuse_batchnorm(net.eval())


def main(argv: Sequence[str] | None = None) -> int:
    """``v2c-hand-tune``: fine-tune the hand window's network to name the object (see the module doc)."""
    p = argparse.ArgumentParser(prog="v2c-hand-tune", description=main.__doc__.splitlines()[0])
    p.add_argument("dataset", help="IIT-V2C-format dataset folder")
    p.add_argument("--out", required=True, help="weights file to write (.pt)")
    for f in fields(HandTuneConfig):
        if f.name not in ("dataset", "out"):
            p.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.add_argument(
        "--resume", action="store_true",
        help="go on with an unfinished run from OUT's .checkpoint.pt (saved after every epoch; same config)",
    )  # fmt: skip
    args = vars(p.parse_args(argv))
    quiet, resume = args.pop("quiet"), args.pop("resume")
    try:
        record = tune(HandTuneConfig(**args), progress=not quiet, resume=resume)
    except (OSError, ValueError) as e:
        print(f"v2c-hand-tune: {e}", file=sys.stderr)
        return 1
    print(json.dumps({k: record[k] for k in ("best_epoch", "val_object_acc")} | {"classes": len(record["classes"])}))
    print(f"tuned hand network: {args['out']}")
    return 0
