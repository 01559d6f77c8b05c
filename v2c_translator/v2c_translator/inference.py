"""Load a trained translator model folder and turn frames or features into commands.

A model folder holds ``config.json`` (format, :class:`~v2c_translator.models.ModelConfig`,
extractor, training config and dataset), ``vocab.json``
(:meth:`v2c_common.vocabulary.Vocabulary.save`), ``model.pt`` (the state dict, float16 by
default), ``metrics.json`` and ``spellings.json`` (:data:`SPELLINGS`). An ensemble folder
(:func:`save_ensemble`) holds, instead of ``model.pt``, one weights file per member
(``model-0.pt`` ...) and lists the members, each with its model and training config, under
``"members"`` in ``config.json``; it loads as an :class:`~v2c_translator.models.Ensemble`. Usage::

    tr = Translator.load("models/v2c-attention-lite0")
    print(tr.translate_frames(frames).text)     # frames: (T, H, W, 3) uint8 RGB
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
from collections.abc import Collection, Sequence
from dataclasses import asdict, dataclass, fields, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import torch

from robot_description.catalog import objects_named
from v2c_common.language import WORDS, CommandParseError, parse
from v2c_common.vocabulary import Vocabulary
from v2c_translator.dataset.loader import sample_uniform
from v2c_translator.features import EXTRACTORS, FeatureExtractor, FeatureStream
from v2c_translator.grounding import DEFAULT_GROUNDING, GroundedGrammar, GroundingConfig, unseen
from v2c_translator.hand_crop import hand_boxes
from v2c_translator.models import Captioner, Ensemble, ModelConfig, beam_decode, greedy_decode

FORMAT = "v2c-translator/1"
CONFIG, VOCAB, WEIGHTS, METRICS = "config.json", "vocab.json", "model.pt", "metrics.json"
ENSEMBLE_WEIGHTS = "model-{}.pt"
"""An ensemble member's weights file (its index in ``config.json``'s ``"members"``)."""
HAND_NET = "hand_net.pt"
"""The tuned hand network (``v2c-hand-tune``) of a model on a ``-handtuned`` extractor."""
SPELLINGS = "spellings.json"
"""A model folder's spelling table (:func:`save_spellings`): the translator writes each command
the way its training split most often spells that command's task (``take milk box`` where the
training split says it more often than ``take milk``). SIM-V2C, like IIT-V2C, names one object by
several words and draws the spelling apart from the video, so the commonest spelling is the most
probable one. Only spellings that name the same robot objects are swapped (``milk`` and ``milk
box``, ``pan handle`` and ``pan``, ``kettle`` and ``coffee``; not ``oil`` for ``oil bottle``, which
names the robot's bottle while ``oil`` names nothing it knows),
so a respelt command moves the robot as the decoder's would. A folder without the file publishes
the decoder's own spelling."""


class ModelLoadError(RuntimeError):
    """A model folder cannot be loaded (missing folder or file, corrupt weights, vocabulary mismatch)."""


@dataclass(frozen=True)
class Translation:
    """One translated clip.

    Attributes:
        text: the command, words separated by single spaces (may be empty if EOC came first),
            spelt as the model folder's :data:`SPELLINGS` table says.
        confidence: the decoded sequence's probability under the model, ``exp(sum log p)`` in [0, 1]
            (of the decoder's own spelling where the table respelt it).
        tokens: the command's words (no special tokens).
        ungrounded: the decoder's own command when grounding replaced it (:mod:`v2c_translator.grounding`),
            else "".
    """

    text: str
    confidence: float
    tokens: list[str]
    ungrounded: str = ""


def save_model(
    model_dir: str | Path,
    model: Captioner,
    vocab: Vocabulary,
    extractor: str,
    metrics: dict | None = None,
    extra: dict | None = None,
    dtype: torch.dtype = torch.float16,
) -> Path:
    """Write a model folder (created if needed; files overwritten).

    Args:
        model_dir: destination folder.
        model: the model; its weights are stored as ``dtype`` (float16 halves the size).
        vocab: the vocabulary the model was trained with (``len(vocab) == model.cfg.vocab_size``).
        extractor: the feature extractor the model expects (a key of ``features.EXTRACTORS``).
        metrics: written to ``metrics.json`` (``{}`` if None).
        extra: more JSON entries for ``config.json`` (training config, dataset, seed ...).

    Returns:
        The folder.
    """
    if len(vocab) != model.cfg.vocab_size:
        raise ValueError(f"vocabulary has {len(vocab)} tokens but the model {model.cfg.vocab_size}")
    if extractor not in EXTRACTORS:
        raise ValueError(f"unknown extractor {extractor!r}")
    if EXTRACTORS[extractor].dim != model.cfg.feature_dim:
        raise ValueError(
            f"extractor {extractor!r} gives {EXTRACTORS[extractor].dim}-d features, the model reads {model.cfg.feature_dim}"
        )
    out = Path(model_dir)
    out.mkdir(parents=True, exist_ok=True)
    config = {
        "format": FORMAT,
        "model": asdict(model.cfg),
        "extractor": extractor,
        "weights_dtype": str(dtype),
        **(extra or {}),
    }
    (out / CONFIG).write_text(json.dumps(config, indent=2) + "\n")
    vocab.save(out / VOCAB)
    torch.save({k: v.detach().cpu().to(dtype) for k, v in model.state_dict().items()}, out / WEIGHTS)
    (out / METRICS).write_text(json.dumps(metrics or {}, indent=2) + "\n")
    return out


def save_ensemble(model_dir: str | Path, runs: Sequence[str | Path], metrics: dict | None = None) -> Path:
    """Write an ensemble model folder from trained model folders (e.g. ``v2c-train`` runs).

    The members must share the extractor and the vocabulary; their weights files are copied as
    ``model-<i>.pt``; ``config.json`` keeps each member's model and training config, seed and
    source folder under ``"members"``, and the first member's ``model`` (for labels), dataset and
    training entries at the top.

    Raises:
        ModelLoadError: a member cannot be loaded, or the members disagree on extractor or vocabulary.
    """
    if not runs:
        raise ModelLoadError("an ensemble needs at least one member")
    loaded = [load_captioner(r) for r in runs]
    _, vocab, first = loaded[0]
    for r, (_, v, c) in zip(runs, loaded, strict=True):
        if "members" in c:
            raise ModelLoadError(f"{r}: already an ensemble")
        if c["extractor"] != first["extractor"] or v != vocab:
            raise ModelLoadError(f"{r}: another extractor or vocabulary than {runs[0]}'s")
    tuned = EXTRACTORS[first["extractor"]].tuned
    if tuned and len({_hand_net(r).read_bytes() for r in runs}) != 1:
        raise ModelLoadError(f"the members' {HAND_NET} files differ: an ensemble shares one tuned hand network")
    out = Path(model_dir)
    out.mkdir(parents=True, exist_ok=True)
    if tuned:
        shutil.copyfile(_hand_net(runs[0]), out / HAND_NET)
    if (Path(runs[0]) / SPELLINGS).is_file():  # the members share the training split
        shutil.copyfile(Path(runs[0]) / SPELLINGS, out / SPELLINGS)
    members = []
    for i, (r, (_, _, c)) in enumerate(zip(runs, loaded, strict=True)):
        shutil.copyfile(Path(r) / WEIGHTS, out / ENSEMBLE_WEIGHTS.format(i))
        members.append(
            {"weights": ENSEMBLE_WEIGHTS.format(i), "source": Path(r).name}
            | {k: c[k] for k in ("model", "train", "seed", "weights_dtype") if k in c}
        )
    config = {k: v for k, v in first.items() if k not in ("seed",)} | {"members": members}
    (out / CONFIG).write_text(json.dumps(config, indent=2) + "\n")
    vocab.save(out / VOCAB)
    (out / METRICS).write_text(json.dumps(metrics or {}, indent=2) + "\n")
    return out


def _robot_objects(text: str) -> tuple[tuple[str, ...], tuple[str, ...]] | None:
    """The robot objects a command's object and target words name (``None``: it does not parse)."""
    try:
        c = parse(text)
    except CommandParseError:
        return None
    return objects_named(c.object, c.verb), objects_named(c.target) if c.target else ()


def save_spellings(model_dir: str | Path, train_commands: Sequence[str], source: str) -> Path:
    """Write a model folder's :data:`SPELLINGS` table from its training split's commands
    (:func:`~v2c_translator.evaluation.spelling_table`, less the respellings that name other
    robot objects); ``source`` says which split that was."""
    from v2c_translator.evaluation import spelling_table

    path = Path(model_dir) / SPELLINGS
    table = {a: b for a, b in spelling_table(train_commands).items() if _robot_objects(a) == _robot_objects(b)}
    path.write_text(json.dumps({"source": source, "commands": len(train_commands), "respell": table}, indent=2) + "\n")
    return path


def load_spellings(model_dir: str | Path, vocab: Vocabulary) -> dict[str, str]:
    """A model folder's :data:`SPELLINGS` table (``{}`` where it has none).

    Raises:
        ModelLoadError: the file is malformed or respells into words ``vocab`` lacks.
    """
    path = Path(model_dir) / SPELLINGS
    if not path.is_file():
        return {}
    try:
        table = json.loads(path.read_text())["respell"]
        if not isinstance(table, dict) or not all(isinstance(v, str) for v in table.values()):
            raise TypeError("'respell' must map command texts to command texts")
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ModelLoadError(f"{path}: malformed spelling table ({e})") from e
    words = set(vocab.words)
    for v in table.values():
        if not set(v.split()) <= words:
            raise ModelLoadError(f"{path}: respells into {v!r}, words the vocabulary lacks")
    return table


def _hand_net(model_dir: str | Path) -> Path:
    """A ``-handtuned`` model folder's tuned hand network file.

    Raises:
        ModelLoadError: the folder has none.
    """
    path = Path(model_dir) / HAND_NET
    if not path.is_file():
        raise ModelLoadError(f"{model_dir}: missing {HAND_NET} (its extractor runs a tuned hand network)")
    return path


def weights_files(model_dir: str | Path) -> list[Path]:
    """The weights files a model folder needs: ``model.pt``, or an ensemble's member files (as
    its ``config.json`` lists them; ``model.pt`` when the config cannot be read)."""
    d = Path(model_dir)
    try:
        members = json.loads((d / CONFIG).read_text()).get("members")
    except (OSError, ValueError, AttributeError):
        members = None
    if not isinstance(members, list):
        return [d / WEIGHTS]
    return [d / str(m.get("weights", "")) for m in members if isinstance(m, dict)]


def model_key(model_dir: str | Path) -> str:
    """A model folder's weights, in 16 hex digits: sha256 over its weights files in order (for a
    single model, sha256(model.pt)). Names recorded outputs, e.g. the fixture bag's expected commands."""
    h = hashlib.sha256()
    for f in weights_files(model_dir):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _model_config(entry: dict, extractor: str) -> ModelConfig:
    known = {f.name for f in fields(ModelConfig)}
    cfg = ModelConfig(**{k: v for k, v in entry["model"].items() if k in known})
    if EXTRACTORS[extractor].dim != cfg.feature_dim:
        raise ModelLoadError(
            f"the model reads {cfg.feature_dim}-d features, extractor {extractor!r} gives {EXTRACTORS[extractor].dim}"
        )
    return cfg


def _load_weights(model: Captioner, path: Path) -> Captioner:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        model.load_state_dict({k: v.float() for k, v in state.items()}, strict=True)
    except Exception as e:  # torch raises many types for a corrupt or foreign file
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise ModelLoadError(f"{path}: corrupt or incompatible weights ({reason[:200]})") from e
    return model


def load_captioner(model_dir: str | Path, device: str = "cpu") -> tuple[Captioner | Ensemble, Vocabulary, dict]:
    """Read a model folder: ``(model in eval mode, vocabulary, config dict)``; an ensemble
    folder gives an :class:`~v2c_translator.models.Ensemble`.

    Raises:
        ModelLoadError: with a one-line reason.
    """
    d = Path(model_dir)
    if not d.is_dir():
        raise ModelLoadError(f"{d}: no such model folder")
    for name in (CONFIG, VOCAB):
        if not (d / name).is_file():
            raise ModelLoadError(f"{d}: missing {name}")
    try:
        config = json.loads((d / CONFIG).read_text())
        if config.get("format") != FORMAT:
            raise ModelLoadError(f"{d / CONFIG}: not a {FORMAT} config (format {config.get('format')!r})")
        if config.get("extractor") not in EXTRACTORS:
            raise ModelLoadError(f"{d / CONFIG}: unknown extractor {config.get('extractor')!r}")
        entries = config["members"] if "members" in config else [config | {"weights": WEIGHTS}]
        if not entries:
            raise ValueError("an ensemble without members")
        cfgs = [_model_config(e, config["extractor"]) for e in entries]
    except ModelLoadError as e:
        raise ModelLoadError(f"{d / CONFIG}: {e}") from e
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise ModelLoadError(f"{d / CONFIG}: malformed config ({e})") from e
    try:
        vocab = Vocabulary.load(d / VOCAB)
    except ValueError as e:
        raise ModelLoadError(str(e)) from e
    models = []
    for entry, cfg in zip(entries, cfgs, strict=True):
        if len(vocab) != cfg.vocab_size:
            raise ModelLoadError(
                f"{d}: vocabulary mismatch: vocab.json has {len(vocab)} tokens, the model {cfg.vocab_size}"
            )
        if not (d / entry["weights"]).is_file():
            raise ModelLoadError(f"{d}: missing {entry['weights']}")
        models.append(_load_weights(Captioner(cfg), d / entry["weights"]))
    model = Ensemble(models) if "members" in config else models[0]
    return model.to(device).eval(), vocab, config


class Translator:
    """A loaded model: frames → CNN features → command.

    Attributes:
        model: the :class:`~v2c_translator.models.Captioner` (or :class:`~v2c_translator.models.Ensemble`).
        vocab: its vocabulary.
        config: the folder's ``config.json`` contents.
        extractor_name: the CNN the model was trained on.
        n_frames: frames per clip the model reads (30 by default).
        feature_dim: per-frame feature width (1280).
        hand_net: the tuned hand network file of a ``-handtuned`` extractor, else ``None``.
        fps: the frame rate of the corpus the model was trained on (frames/s, from the dataset's
            generation settings in its config), or ``None`` where the config does not say (the
            real IIT-V2C).
        spellings: decoded command text → the text published (the folder's :data:`SPELLINGS`
            table; ``{}``: the decoder's own spelling).
    """

    def __init__(
        self,
        model: Captioner | Ensemble,
        vocab: Vocabulary,
        config: dict,
        device: str = "cpu",
        runtime: str | None = None,
        hand_net: Path | None = None,
        spellings: dict[str, str] | None = None,
    ):
        self.model = model.eval()
        self.vocab = vocab
        self.config = config
        self.device = device
        self.runtime = runtime
        self.extractor_name: str = config["extractor"]
        self.n_frames: int = model.cfg.n_frames
        self.feature_dim: int = model.cfg.feature_dim
        self.hand_net = hand_net
        self.spellings = dict(spellings or {})
        fps = config.get("dataset", {}).get("generation", {}).get("config", {}).get("fps")
        self.fps: float | None = float(fps) if fps else None

    @classmethod
    def load(cls, model_dir: str | Path, device: str = "cpu", runtime: str | None = None) -> Translator:
        """Load a model folder written by :func:`save_model`; ``runtime`` runs the CNN (see
        :class:`~v2c_translator.features.FeatureExtractor`; default ONNX Runtime on the CPU).

        Raises:
            ModelLoadError: missing folder or file, malformed config, corrupt weights, vocabulary mismatch.
        """
        model, vocab, config = load_captioner(model_dir, device)
        hand_net = _hand_net(model_dir) if EXTRACTORS[config["extractor"]].tuned else None
        return cls(model, vocab, config, device, runtime, hand_net, load_spellings(model_dir, vocab))

    @classmethod
    def create_untrained(
        cls,
        model_dir: str | Path,
        extractor: str = "efficientnet-lite0",
        rnn: str = "lstm",
        vocab: Vocabulary | None = None,
        arch: str = "paper",
        hidden: int = 512,
        seed: int = 0,
        duration: bool = False,
        fps: float | None = None,
    ) -> Translator:
        """Write a real but untrained model folder (random weights from ``seed``) and load it.

        ``vocab`` defaults to every word of the command language; ``fps``: the corpus frame rate
        its config records (default: none). For tests of code that needs a model folder; its
        outputs are valid vocabulary words but meaningless.
        """
        vocab = vocab or Vocabulary(sorted(WORDS))
        torch.manual_seed(seed)
        cfg = ModelConfig(
            vocab_size=len(vocab),
            arch=arch,
            rnn=rnn,
            feature_dim=EXTRACTORS[extractor].dim,
            hidden=hidden,
            embed=hidden,
            cells=EXTRACTORS[extractor].cells,
            uncentred=1 if EXTRACTORS[extractor].hand else 0,
            duration=duration,
        )
        extra = {"trained": False, "seed": seed} | (
            {"dataset": {"generation": {"config": {"fps": fps}}}} if fps else {}
        )
        save_model(model_dir, Captioner(cfg), vocab, extractor, metrics={}, extra=extra)
        return cls.load(model_dir)

    @cached_property
    def extractor(self) -> FeatureExtractor:
        """The CNN (loaded on first use): pretrained, with the model's tuned hand network if it has one."""
        return FeatureExtractor(self.extractor_name, device=self.device, runtime=self.runtime, hand_net=self.hand_net)

    def extract(self, frames: np.ndarray, boxes: np.ndarray | None = None) -> np.ndarray:
        """``(T, H, W, 3)`` uint8 RGB frames of any size → ``(T, feature_dim)`` float32 features (batched).

        ``boxes``: the hand windows of a ``-hand`` extractor (default: tracked over ``frames``, taken as one clip).
        """
        return self.extractor(frames, boxes)

    def stream(self) -> FeatureStream:
        """A per-clip feature stream for frames that come in batches (the node's); reset it between clips."""
        return FeatureStream(self.extractor)

    def _prepare(self, features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All of a clip's ``(T, D)`` features → ``(n, D)`` uniformly sampled and padded, ``(n,)`` mask."""
        if not isinstance(features, np.ndarray) or features.ndim != 2 or features.shape[1] != self.feature_dim:
            shape = getattr(features, "shape", None)
            raise ValueError(f"features must be a (T, {self.feature_dim}) array, got shape {shape}")
        if features.shape[0] == 0:
            raise ValueError("features must hold at least one frame (T >= 1)")
        if not np.isfinite(features).all():
            raise ValueError("features contain NaN or infinite values")
        picked = features[sample_uniform(features.shape[0], self.n_frames)].astype(np.float32)
        out = np.empty((self.n_frames, self.feature_dim), dtype=np.float32)
        out[: len(picked)] = picked
        out[len(picked) :] = self.extractor.padding_feature if len(picked) < self.n_frames else 0.0
        mask = np.arange(self.n_frames) < len(picked)
        return out, mask

    def _translation(self, ids: list[int], logprob: float) -> Translation:
        text = " ".join(self.vocab.decode(ids).split())
        text = self.spellings.get(text, text)
        return Translation(text=text, confidence=float(math.exp(logprob)), tokens=text.split())

    def translate_clips(
        self, features: np.ndarray, masks: np.ndarray, beam: int = 1, lengths: np.ndarray | None = None
    ) -> list[Translation]:
        """Translate already sampled and padded clips: ``(N, n, D)`` features, ``(N, n)`` bool
        masks, ``(N,)`` frame counts before sampling (needed by a model that reads durations)."""
        if beam < 1:
            raise ValueError(f"beam width must be >= 1, got {beam}")
        f = torch.as_tensor(features, dtype=torch.float32, device=self.device)
        m = torch.as_tensor(masks, dtype=torch.bool, device=self.device)
        n = None if lengths is None else torch.as_tensor(lengths, dtype=torch.int64, device=self.device)
        if beam == 1:
            tokens, logprob = greedy_decode(self.model, f, m, lengths=n)
            return [self._translation(t.tolist(), float(lp)) for t, lp in zip(tokens, logprob, strict=True)]
        one = [None if n is None else n[i : i + 1] for i in range(len(f))]
        return [
            self._translation(*beam_decode(self.model, f[i : i + 1], m[i : i + 1], beam, lengths=one[i]))
            for i in range(len(f))
        ]

    def translate_features(
        self,
        features: np.ndarray,
        beam: int = 1,
        seen: Collection[str] | None = None,
        grounding: GroundingConfig = DEFAULT_GROUNDING,
        length: int | None = None,
        fps: float | None = None,
    ) -> Translation:
        """All of one clip's per-frame features ``(T, D)`` → its command.

        Samples ``n_frames`` frames uniformly (as in training) and pads short clips with the
        ImageNet mean frame's feature. ``beam`` 1 is greedy decoding. ``seen``: the catalog names
        of the objects the robot sees; a command naming none of them is grounded in them
        (:meth:`ground`). ``None``: not grounded. ``length``: the clip's frame count, where
        ``features`` are those of its sampled frames only (:meth:`clip_features`); default ``T``.
        ``fps``: the frame rate the clip was recorded at (frames/s; default: the model's
        :attr:`fps`): a model that reads durations is given the clip's length in frames at its
        corpus's rate (:meth:`duration_frames`).

        Raises:
            ValueError: wrong shape, no frames, non-finite values, ``beam < 1``, ``length < T`` or ``fps <= 0``.
        """
        if length is not None and length < len(features):
            raise ValueError(f"length {length}: a clip of at least the {len(features)} frames given")
        f, m = self._prepare(features)
        n = self.duration_frames(len(features) if length is None else length, fps)
        return self.translate_sampled(f, m, beam, seen, grounding, n)

    def duration_frames(self, frames: int, fps: float | None = None) -> int:
        """A clip of ``frames`` frames recorded at ``fps`` frames/s, as a frame count at the
        model's corpus rate :attr:`fps`: ``max(1, round(frames * self.fps / fps))`` (a 30 fps
        clip of 60 frames is 30 frames of a 15 fps corpus); ``frames`` itself where ``fps`` is
        ``None`` or the model's rate is unknown.

        Raises:
            ValueError: ``fps <= 0`` or not finite.
        """
        if fps is None:
            return frames
        if not math.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps must be a positive frame rate (frames/s), got {fps}")
        return frames if self.fps is None else max(1, round(frames * self.fps / fps))

    def translate_sampled(
        self,
        features: np.ndarray,
        mask: np.ndarray,
        beam: int = 1,
        seen: Collection[str] | None = None,
        grounding: GroundingConfig = DEFAULT_GROUNDING,
        length: int | None = None,
    ) -> Translation:
        """One already sampled and padded clip (``(n, D)`` features, ``(n,)`` mask) → its command,
        grounded in ``seen`` as :meth:`translate_features`. ``length``: the clip's frame count
        before sampling (a model that reads durations needs it)."""
        lengths = None if length is None else np.array([length])
        first = self.translate_clips(features[None], mask[None], beam, lengths)[0]
        if seen is None or not grounding.enabled:
            return first
        return self.ground(features, mask, first, seen, grounding, length)

    def ground(
        self,
        features: np.ndarray,
        mask: np.ndarray,
        first: Translation,
        seen: Collection[str],
        grounding: GroundingConfig,
        length: int | None = None,
    ) -> Translation:
        """For one sampled and padded clip (``(n, D)`` features, ``(n,)`` mask, ``length`` frames
        before sampling) decoded as ``first``:
        ``first`` if it names only ``seen`` objects (or nothing), else the most probable command
        that keeps its words up to the first phrase naming nothing seen
        (:func:`~v2c_translator.grounding.unseen`) and names seen objects (a beam search
        constrained by :class:`~v2c_translator.grounding.GroundedGrammar`), unless there is none
        at least ``grounding.min_ratio`` as probable: then ``first``."""
        where = unseen(first.text, seen)
        if where is None:
            return first
        grammar = GroundedGrammar(seen, self.vocab.words)
        if grammar.empty:
            return first
        keep = where[0]
        vocab = self.vocab
        forced = [vocab.id(w) for w in keep]

        def allowed(ids: list[int]) -> list[int]:
            if len(ids) < len(forced):
                return [forced[len(ids)]]
            words = [vocab.word(i) for i in ids]
            nxt = [vocab.id(w) for w in grammar.next_words(words)]
            return [*nxt, vocab.eoc_id] if grammar.may_end(words) else nxt

        f = torch.as_tensor(features[None], dtype=torch.float32, device=self.device)
        m = torch.as_tensor(mask[None], dtype=torch.bool, device=self.device)
        n = None if length is None else torch.tensor([length], device=self.device)
        ids, logprob = beam_decode(self.model, f, m, grounding.beam, allowed=allowed, lengths=n)
        if not ids or logprob < math.log(grounding.min_ratio) + math.log(max(first.confidence, 1e-300)):
            return first
        return replace(self._translation(ids, logprob), ungrounded=first.text)

    def clip_features(self, frames: np.ndarray) -> np.ndarray:
        """All of one clip's ``(T, H, W, 3)`` uint8 RGB frames → the ``(n, D)`` features of its
        sampled frames (only those go through the CNN; the hand is tracked over every frame)."""
        if not isinstance(frames, np.ndarray) or frames.ndim != 4 or len(frames) == 0:
            raise ValueError(
                f"frames must be a non-empty (T, H, W, 3) uint8 array, got shape {getattr(frames, 'shape', None)}"
            )
        picked = sample_uniform(len(frames), self.n_frames)
        boxes = hand_boxes(frames)[picked] if self.extractor.hand else None
        return self.extract(frames[picked], boxes)

    def translate_frames(
        self,
        frames: np.ndarray,
        beam: int = 1,
        seen: Collection[str] | None = None,
        grounding: GroundingConfig = DEFAULT_GROUNDING,
        fps: float | None = None,
    ) -> Translation:
        """All of one clip's ``(T, H, W, 3)`` uint8 RGB frames → its command (:meth:`clip_features`;
        ``seen``, ``grounding``, ``fps``: as :meth:`translate_features`)."""
        return self.translate_features(self.clip_features(frames), beam, seen, grounding, len(frames), fps)
