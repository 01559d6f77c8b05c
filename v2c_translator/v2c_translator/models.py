"""Video-to-command sequence models over per-frame CNN features, with greedy and beam-search decoding.

Five architectures share one decoder interface (``encode`` → ``init_state`` → ``step``):

- ``paper``: Nguyen et al. 2018. An encoder RNN reads the ``n`` frame features; at word step ``t``
  the decoder RNN's input is the encoder hidden state ``h_t`` (zeros once ``t >= n``: the encoder
  states padded to the sentence length) concatenated with the previous word's embedding. The
  decoder starts from a fixed state drawn uniformly from [-0.1, 0.1].
- ``meanpool``: Venugopalan et al. 2015. The mean of the real frames' features, concatenated with
  the previous word's embedding, is the decoder input at every step.
- ``seq2seq``: encoder-state injection. The encoder's state after the last real frame is the
  decoder's initial state; the decoder input is the previous word's embedding.
- ``attention`` (ours): seq2seq plus additive (Bahdanau) temporal attention over the encoder
  states of the real frames; the context vector joins the decoder input and the output layer.
- ``cellattention`` (ours): spatio-temporal attention for grid features (``cells > 1``). Each
  (frame, cell) pair gets a memory slot: the encoder RNN's state after that frame plus a linear
  map of the cell's own vector and a learned embedding of the cell's position, so the decoder's
  additive attention ranges over ``n × cells`` slots (270 for 30 frames of a 3×3 grid) and can pick
  the cell where the hand meets the object (``attention`` only sees a frame's cells flattened).
  Shapes: cell vectors ``u`` ``(B, n, cells, P)`` (``P = proj``, or the channels per cell without
  a projection) feed the encoder RNN flattened, ``(B, n, cells * P)`` → states ``h`` ``(B, n, H)``;
  slot ``(t, k) = h_t + W (u_tk + pos_k)`` ``(B, n * cells, H)``, masked where frame ``t`` is padding.
  With ``cells = 1`` it is ``attention`` with one extra term per frame.

Any of them may also read each clip's duration (``ModelConfig.duration``): ``log(T / n)`` joins
every frame's encoder input, ``T`` the clip's frame count before sampling.

Shapes: features ``(B, n, D)`` float32, frame mask ``(B, n)`` bool (real frames first),
frame counts ``lengths`` ``(B,)`` int64 (read by ``duration`` models only), tokens ``(B, L)``
int64 vocabulary ids. Every parameter starts uniform in [-0.1, 0.1] (paper).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional as F

ARCHS: tuple[str, ...] = ("paper", "meanpool", "seq2seq", "attention", "cellattention")
RNNS: tuple[str, ...] = ("lstm", "gru")
PAD_ID, BOS_ID, EOC_ID = 0, 1, 2
"""Special ids, as in :class:`v2c_common.vocabulary.Vocabulary`."""

State = tuple[Tensor, ...]
"""Decoder RNN state: ``(h, c)`` for an LSTM, ``(h,)`` for a GRU; each ``(B, hidden)``."""
Memory = dict[str, Tensor]
"""What ``encode`` gives the decoder; every tensor is batch-first."""


@dataclass(frozen=True)
class ModelConfig:
    """Architecture hyper-parameters (defaults: the paper's).

    Attributes:
        vocab_size: number of token ids (specials included).
        arch: one of :data:`ARCHS`.
        rnn: ``lstm`` or ``gru``.
        feature_dim: per-frame feature width D.
        hidden: RNN hidden units.
        embed: word-embedding width.
        n_frames: frames per clip n.
        max_words: longest generated command, EOC included.
        dropout: dropout on the frame features and on the decoder output (0: none, as in the paper).
        init_range: parameters and the paper's first decoder state are uniform in ±this.
        center: subtract each clip's mean real-frame feature from its frames (removes the static
            scene and keeps what changes: the moving hands and objects); off in the paper.
        cells: spatial cells each frame's feature holds (1: globally pooled; 9: a 3×3 grid,
            ``features.EXTRACTORS[...-grid3]``), stored channel-major (``feature_dim / cells``
            channels, each over all cells).
        proj: if > 0, a linear map shared by every cell takes its channels to ``proj`` values
            (with a ReLU) before the encoder, which then reads ``cells * proj`` values per frame
            (what one channel means does not depend on where it is seen: fewer parameters to learn).
        uncentred: the last this many cells are left out of ``center`` (the hand window of the
            ``-hand`` extractors: what it shows all clip long is the object, not the scene).
        hand_dropout: in training, the probability that a clip's ``uncentred`` cells (the hand
            window) are zeroed in all its frames, so the decoder also learns to name objects
            from the grid cells (0: off; 1: never shown the hand window). Never applied when decoding.
        duration: the encoder also reads, with every frame, ``log(T / n_frames)``, ``T`` the
            clip's frame count before sampling (``lengths`` of :meth:`Captioner.encode`): uniform
            sampling to ``n_frames`` hides how long a clip longer than that lasted, and a long still
            ``hold`` then looks like a short ``reach``.
    """

    vocab_size: int
    arch: str = "paper"
    rnn: str = "lstm"
    feature_dim: int = 1280
    hidden: int = 512
    embed: int = 512
    n_frames: int = 30
    max_words: int = 30
    dropout: float = 0.0
    init_range: float = 0.1
    center: bool = False
    cells: int = 1
    proj: int = 0
    uncentred: int = 0
    hand_dropout: float = 0.0
    duration: bool = False

    def __post_init__(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"arch must be one of {ARCHS}, got {self.arch!r}")
        if self.rnn not in RNNS:
            raise ValueError(f"rnn must be one of {RNNS}, got {self.rnn!r}")
        if min(self.vocab_size - 4, self.feature_dim, self.hidden, self.embed, self.n_frames, self.max_words) < 1:
            raise ValueError(f"sizes must be positive (and vocab_size > 4): {self}")
        if self.cells < 1 or self.feature_dim % self.cells or self.proj < 0:
            raise ValueError(f"feature_dim {self.feature_dim} must split into cells={self.cells}; proj >= 0")
        if not 0 <= self.uncentred <= self.cells:
            raise ValueError(f"uncentred must be in 0..cells={self.cells}, got {self.uncentred}")
        if not 0 <= self.hand_dropout <= 1 or (self.hand_dropout and not self.uncentred):
            raise ValueError(f"hand_dropout must be in [0, 1] and needs uncentred cells, got {self.hand_dropout}")

    @property
    def encoder_input(self) -> int:
        """Values per frame the encoder (or the mean-pool decoder) reads."""
        return (self.cells * self.proj if self.proj else self.feature_dim) + int(self.duration)


class Captioner(nn.Module):
    """One of the :data:`ARCHS` models; see the module docstring."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        self.cfg = cfg
        h, e, d = cfg.hidden, cfg.embed, cfg.encoder_input
        rnn_cls = nn.LSTM if cfg.rnn == "lstm" else nn.GRU
        cell_cls = nn.LSTMCell if cfg.rnn == "lstm" else nn.GRUCell
        self.embedding = nn.Embedding(cfg.vocab_size, e)
        if cfg.proj:
            self.cell_proj = nn.Linear(cfg.feature_dim // cfg.cells, cfg.proj)
        attends = cfg.arch in ("attention", "cellattention")
        dec_in = {"paper": h + e, "meanpool": d + e, "seq2seq": e}.get(cfg.arch, h + e)
        self.decoder = cell_cls(dec_in, h)
        if cfg.arch != "meanpool":
            self.encoder = rnn_cls(d, h, batch_first=True)
        if cfg.arch == "cellattention":
            width = cfg.proj or cfg.feature_dim // cfg.cells  # values per cell
            self.cell_pos = nn.Parameter(torch.empty(cfg.cells, width))
            self.cell_mem = nn.Linear(width, h)
        if attends:
            self.att_key = nn.Linear(h, h, bias=False)
            self.att_query = nn.Linear(h, h)
            self.att_v = nn.Linear(h, 1, bias=False)
        self.dropout = nn.Dropout(cfg.dropout)
        self.out = nn.Linear(2 * h if attends else h, cfg.vocab_size)
        for p in self.parameters():
            nn.init.uniform_(p, -cfg.init_range, cfg.init_range)
        n_state = 2 if cfg.rnn == "lstm" else 1
        self.register_buffer("state0", torch.empty(n_state, h).uniform_(-cfg.init_range, cfg.init_range))

    # -- encoder ------------------------------------------------------------------------------
    def _uncentred_values(self, feats: Tensor) -> Tensor:
        """``(D,)`` bool: True for the values of the last ``uncentred`` cells (the hand window) of
        ``(..., D)`` features, which are channel-major: value ``i`` belongs to cell ``i % cells``."""
        cell = torch.arange(feats.shape[-1], device=feats.device) % self.cfg.cells
        return cell >= self.cfg.cells - self.cfg.uncentred

    def encode(self, feats: Tensor, mask: Tensor, steps: int | None = None, lengths: Tensor | None = None) -> Memory:
        """``(B, n, D)`` features and ``(B, n)`` mask → the decoder's memory.

        ``lengths``: ``(B,)`` each clip's frame count before sampling (>= 1); needed, and only
        read, with ``cfg.duration``.

        ``steps``: decoder steps that will be run. The ``paper`` decoder reads encoder state
        ``h_t`` at step ``t`` only, so just the first ``steps`` states are computed (the encoder is
        causal: the same values, 3-4x less work in training where commands are short).
        """
        if feats.ndim != 3 or feats.shape[-1] != self.cfg.feature_dim or mask.shape != feats.shape[:2]:
            raise ValueError(
                f"features must be (B, n, {self.cfg.feature_dim}) with a (B, n) mask, got {tuple(feats.shape)}, {tuple(mask.shape)}"
            )
        if not bool(mask.any(dim=1).all()):
            raise ValueError("every clip needs at least one real frame (mask all False)")
        maskf = mask.to(feats.dtype)
        if self.cfg.center:
            mean = (feats * maskf[..., None]).sum(1, keepdim=True) / maskf.sum(1)[:, None, None]
            if self.cfg.uncentred:
                mean = mean * ~self._uncentred_values(feats)
            feats = (feats - mean) * maskf[..., None]
        feats = self.dropout(feats)
        b, n, _ = feats.shape
        if self.training and self.cfg.hand_dropout:
            dropped = torch.rand(b, 1, 1, device=feats.device) < self.cfg.hand_dropout  # per clip
            feats = feats.masked_fill(dropped & self._uncentred_values(feats), 0.0)
        cells = feats.view(b, n, -1, self.cfg.cells).transpose(2, 3)  # (B, n, cells, channels)
        if self.cfg.proj:
            cells = F.relu(self.cell_proj(cells))  # (B, n, cells, proj)
            feats = cells.flatten(2)
        if self.cfg.duration:
            feats = torch.cat([feats, self._log_duration(lengths, b, feats).expand(b, n, 1) * maskf[..., None]], dim=-1)
        if self.cfg.arch == "meanpool":
            return {"pooled": (feats * maskf[..., None]).sum(1) / maskf.sum(1, keepdim=True)}
        if self.cfg.arch == "paper":
            out, _ = self.encoder(feats if steps is None else feats[:, :steps])
            return {"enc": out}
        lengths = mask.sum(1).cpu()
        packed = nn.utils.rnn.pack_padded_sequence(feats, lengths, batch_first=True, enforce_sorted=False)
        out, last = self.encoder(packed)
        out, _ = nn.utils.rnn.pad_packed_sequence(out, batch_first=True, total_length=feats.shape[1])
        last = last if isinstance(last, tuple) else (last,)
        memory = {f"state{i}": s[0] for i, s in enumerate(last)}
        if self.cfg.arch == "attention":
            memory |= {"enc": out, "keys": self.att_key(out), "mask": mask}
        elif self.cfg.arch == "cellattention":
            # slot (t, k) = frame t's encoder state + cell k's own vector and position: (B, n * cells, H)
            slots = (out[:, :, None] + self.cell_mem(cells + self.cell_pos)).flatten(1, 2)
            slot_mask = mask[:, :, None].expand(-1, -1, self.cfg.cells).flatten(1)  # (B, n * cells)
            memory |= {"enc": slots, "keys": self.att_key(slots), "mask": slot_mask}
        return memory

    def _log_duration(self, lengths: Tensor | None, b: int, like: Tensor) -> Tensor:
        """``(B, 1, 1)`` ``log(T / n_frames)`` of ``(B,)`` frame counts ``lengths``."""
        if lengths is None:
            raise ValueError("this model reads each clip's frame count before sampling (duration): pass lengths")
        if lengths.shape != (b,) or bool((lengths < 1).any()):
            raise ValueError(f"lengths must be (B,) = ({b},) frame counts >= 1, got {tuple(lengths.shape)}")
        return torch.log(lengths.to(like.dtype) / self.cfg.n_frames).view(b, 1, 1)

    def init_state(self, memory: Memory) -> State:
        """The decoder's first state ``(B, hidden)`` per component."""
        if self.cfg.arch in ("seq2seq", "attention", "cellattention"):
            return tuple(memory[f"state{i}"] for i in range(len(self.state0)))
        b = next(iter(memory.values())).shape[0]
        return tuple(s.expand(b, -1).contiguous() for s in self.state0)

    # -- decoder ------------------------------------------------------------------------------
    def step(self, memory: Memory, state: State, prev: Tensor, t: int) -> tuple[Tensor, State]:
        """One decoder step: previous tokens ``(B,)`` at word position ``t`` → logits ``(B, V)``, new state."""
        emb = self.embedding(prev)
        arch = self.cfg.arch
        if arch == "paper":
            enc = memory["enc"]
            vis = enc[:, t] if t < enc.shape[1] else enc.new_zeros(enc.shape[0], enc.shape[2])
            x = torch.cat([vis, emb], dim=-1)
        elif arch == "meanpool":
            x = torch.cat([memory["pooled"], emb], dim=-1)
        elif arch in ("attention", "cellattention"):
            score = self.att_v(torch.tanh(memory["keys"] + self.att_query(state[0])[:, None])).squeeze(-1)
            weights = score.masked_fill(~memory["mask"], float("-inf")).softmax(-1)
            context = torch.bmm(weights[:, None], memory["enc"]).squeeze(1)
            x = torch.cat([context, emb], dim=-1)
        else:
            x = emb
        new = self.decoder(x, state if self.cfg.rnn == "lstm" else state[0])
        new = new if isinstance(new, tuple) else (new,)
        top = self.dropout(new[0])
        if arch in ("attention", "cellattention"):
            top = torch.cat([top, context], dim=-1)
        return self.out(top), new

    def forward(self, feats: Tensor, mask: Tensor, tokens_in: Tensor, lengths: Tensor | None = None) -> Tensor:
        """Teacher forcing: ``tokens_in`` ``(B, L)`` (BOS then words) → logits ``(B, L, V)``
        (``lengths``: as :meth:`encode`)."""
        memory = self.encode(feats, mask, steps=tokens_in.shape[1], lengths=lengths)
        state = self.init_state(memory)
        logits = []
        for t in range(tokens_in.shape[1]):
            lt, state = self.step(memory, state, tokens_in[:, t], t)
            logits.append(lt)
        return torch.stack(logits, dim=1)


class Ensemble(nn.Module):
    """Captioners trained apart (other seeds or settings) on the same features and vocabulary,
    decoding as one: at each step the members' log-probabilities are averaged (a product of
    experts, renormalised by the decoders' ``log_softmax``). Same interface as :class:`Captioner`
    for decoding (``cfg`` is the first member's; encode, init_state, step)."""

    def __init__(self, members: Sequence[Captioner]):
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        first = members[0].cfg
        for m in members[1:]:
            if (m.cfg.vocab_size, m.cfg.feature_dim, m.cfg.n_frames) != (
                first.vocab_size,
                first.feature_dim,
                first.n_frames,
            ):
                raise ValueError("ensemble members must share vocabulary size, feature width and frames per clip")
        self.members = nn.ModuleList(members)
        self.cfg = first

    def encode(self, feats: Tensor, mask: Tensor, steps: int | None = None, lengths: Tensor | None = None) -> Memory:
        """Every member's memory, its keys prefixed by the member's index (``"0.enc"``)."""
        return {
            f"{i}.{k}": v for i, m in enumerate(self.members) for k, v in m.encode(feats, mask, steps, lengths).items()
        }

    def _split(self, memory: Memory, i: int) -> Memory:
        prefix = f"{i}."
        return {k[len(prefix) :]: v for k, v in memory.items() if k.startswith(prefix)}

    def init_state(self, memory: Memory) -> State:
        """The members' first states, concatenated."""
        return tuple(s for i, m in enumerate(self.members) for s in m.init_state(self._split(memory, i)))

    def step(self, memory: Memory, state: State, prev: Tensor, t: int) -> tuple[Tensor, State]:
        """One step of every member → the mean of their log-probabilities ``(B, V)``, new states."""
        logps, new, j = [], [], 0
        for i, m in enumerate(self.members):
            n = len(m.state0)
            lt, st = m.step(self._split(memory, i), state[j : j + n], prev, t)
            logps.append(lt.log_softmax(-1))
            new.extend(st)
            j += n
        return torch.stack(logps).mean(0), tuple(new)


def sequence_loss(logits: Tensor, targets: Tensor, target_mask: Tensor) -> Tensor:
    """Mean cross-entropy over real target tokens only: ``(B, L, V)``, ``(B, L)``, ``(B, L)`` bool → scalar."""
    ce = F.cross_entropy(logits.flatten(0, 1), targets.flatten(), reduction="none").view_as(targets)
    m = target_mask.to(ce.dtype)
    return (ce * m).sum() / m.sum().clamp_min(1.0)


@torch.inference_mode()
def greedy_decode(
    model: Captioner, feats: Tensor, mask: Tensor, max_words: int | None = None, lengths: Tensor | None = None
) -> tuple[Tensor, Tensor]:
    """Greedy decoding of a batch (``lengths``: as :meth:`Captioner.encode`).

    Returns:
        ``(tokens, logprob)``: ``(B, L)`` int64 ids ending with EOC (PAD after it; no EOC if
        ``max_words`` was reached) and ``(B,)`` the sequences' summed log-probabilities (nats).
    """
    max_words = max_words or model.cfg.max_words
    memory = model.encode(feats, mask, lengths=lengths)
    state = model.init_state(memory)
    b = feats.shape[0]
    prev = torch.full((b,), BOS_ID, dtype=torch.long, device=feats.device)
    done = torch.zeros(b, dtype=torch.bool, device=feats.device)
    logprob = torch.zeros(b, device=feats.device)
    out = []
    for t in range(max_words):
        logits, state = model.step(memory, state, prev, t)
        lp = logits.log_softmax(-1)
        tok = lp.argmax(-1)
        logprob += torch.where(done, 0.0, lp.gather(1, tok[:, None]).squeeze(1))
        tok = tok.masked_fill(done, PAD_ID)
        out.append(tok)
        done |= tok == EOC_ID
        prev = tok
        if bool(done.all()):
            break
    return torch.stack(out, dim=1), logprob


@torch.inference_mode()
def beam_decode(
    model: Captioner,
    feats: Tensor,
    mask: Tensor,
    width: int,
    max_words: int | None = None,
    allowed: Callable[[list[int]], Sequence[int]] | None = None,
    lengths: Tensor | None = None,
) -> tuple[list[int], float]:
    """Beam search for one clip (``feats`` ``(1, n, D)``, ``mask`` ``(1, n)``, ``lengths`` ``(1,)``
    as :meth:`Captioner.encode`).

    Among each step's ``k`` best extensions (``k`` = live beams), those ending in EOC are set
    aside as finished and the beam narrows by as many; the search ends when no beam is live or
    ``max_words`` is reached (live beams then count as finished). Width 1 is exactly greedy.

    ``allowed`` constrains the search: given a beam's ids so far, the ids that may come next
    (EOC among them where the sequence may end); the others are never extended. Scores stay the
    model's own log-probabilities (not renormalised over the allowed ids).

    Returns:
        ``(tokens, logprob)``: the best sequence's ids (EOC last when it ended) and its summed
        log-probability (nats); ``([], -inf)`` when ``allowed`` leaves nothing to extend.
    """
    if width < 1:
        raise ValueError(f"beam width must be >= 1, got {width}")
    if feats.shape[0] != 1:
        raise ValueError(f"beam_decode takes one clip, got a batch of {feats.shape[0]}")
    max_words = max_words or model.cfg.max_words
    memory1 = memory = model.encode(feats, mask, lengths=lengths)  # every beam row shares the clip's memory
    state = model.init_state(memory)
    seqs: list[list[int]] = [[]]
    scores = torch.zeros(1, device=feats.device)
    prev = torch.full((1,), BOS_ID, dtype=torch.long, device=feats.device)
    finished: list[tuple[float, list[int]]] = []
    k = width
    for t in range(max_words):
        logits, state = model.step(memory, state, prev, t)
        logp = logits.log_softmax(-1)
        if allowed is not None:
            barred = torch.full_like(logp, -math.inf)
            for r, seq in enumerate(seqs):
                barred[r, list(allowed(seq))] = 0.0
            logp = logp + barred
        cand = (scores[:, None] + logp).flatten()
        top_scores, top_idx = cand.topk(min(k, cand.numel()))
        vocab = logits.shape[-1]
        keep_rows, keep_toks, keep_scores = [], [], []
        for s, i in zip(top_scores.tolist(), top_idx.tolist(), strict=True):
            if s == -math.inf:  # barred, and so is everything after it
                break
            row, tok = divmod(i, vocab)
            if tok == EOC_ID:
                finished.append((s, [*seqs[row], tok]))
            else:
                keep_rows.append(row)
                keep_toks.append(tok)
                keep_scores.append(s)
        k = len(keep_rows)
        if k == 0:
            break
        rows = torch.tensor(keep_rows, device=feats.device)
        seqs = [[*seqs[r], tok] for r, tok in zip(keep_rows, keep_toks, strict=True)]
        scores = torch.tensor(keep_scores, device=feats.device)
        state = tuple(s[rows] for s in state)
        memory = {name: v.expand(k, *v.shape[1:]) for name, v in memory1.items()}
        prev = torch.tensor(keep_toks, device=feats.device)
    else:
        finished.extend((s, seq) for s, seq in zip(scores.tolist(), seqs, strict=True))
    if not finished:
        return [], -math.inf
    best_score, best = max(finished, key=lambda f: f[0])
    return best, best_score
