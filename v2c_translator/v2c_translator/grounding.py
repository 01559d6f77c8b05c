"""Grounded decoding: a command that names what the robot sees, when the decoder's names nothing it sees.

The translator reads only the demonstration, so its best command may name an object that is not
in front of the robot (``transfer fruit to bowl`` where only a pan stands: the executor refuses,
"no bowl seen"). Given the objects the robot's vision reports (catalog names), the translator
then keeps the command's words up to the first phrase that names nothing seen (:func:`unseen`)
and searches again for the rest among the commands whose object and target words name seen
objects (:class:`GroundedGrammar`, a constraint on beam search: ``<hand> <verb> <object> [to
<target>]``, the object and target among the seen objects' command names): ``transfer fruit to
pan``. The repair is taken unless the model finds it much less probable than its first choice
(:attr:`GroundingConfig.min_ratio`: the robot should then rather refuse the command than act on
a guess). Commands that name no object (labels such as ``garbage``) are never replaced.

Only the words that name nothing seen change: letting the hand and verb change too (the most
probable grounded command overall) turned ``lefthand transfer fruit to bowl`` into ``lefthand
reach fruit`` where a pan stood (watch-and-act seed 7,000,039). A repaired target is a container
(a catalog object with an opening: cup, bowl, pan, plate, ...) whenever one besides the object is
seen: 565 of the 590 targets in the real IIT-V2C annotations name one, and every SIM-V2C target
does; left free, the model turned the same clip's ``to bowl`` into ``to fruit`` where an apple, an
orange and a pan stood.

Pure: no ROS, no torch. The word → object mapping is the executor's
(:func:`robot_description.catalog.objects_named`).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass

from robot_description.catalog import CATALOG, OBJECTS_BY_COMMAND_NAME, STIR_VERBS, STIRRED_IN, objects_named
from v2c_common.language import HANDS, TARGET_MARKER, VERBS, CommandParseError, parse


@dataclass(frozen=True)
class GroundingConfig:
    """How the translator grounds its commands in the robot's view.

    Attributes:
        enabled: ground at all (off: the decoder's command is published as it is).
        beam: beam width of the constrained search (≥ 1).
        min_ratio: the grounded command replaces the decoder's only if its probability is at
            least this fraction of the decoder's (0 < min_ratio ≤ 1; 1 would never replace).
    """

    enabled: bool = True
    beam: int = 5
    min_ratio: float = 0.01

    def __post_init__(self) -> None:
        if self.beam < 1:
            raise ValueError(f"grounding beam must be >= 1, got {self.beam}")
        if not 0.0 < self.min_ratio <= 1.0:
            raise ValueError(f"grounding min_ratio must be in (0, 1], got {self.min_ratio}")


DEFAULT_GROUNDING = GroundingConfig()
"""The defaults (the translator node's and ``v2c-eval watch-and-act``'s)."""


def distinct_pair(obj: Sequence[str], target: Sequence[str], seen: Collection[str], verb: str | None = None) -> bool:
    """True when object words ``obj`` (of ``verb``) and target words ``target`` can name two
    different seen objects, as the executor needs (the target is never the object itself:
    ``transfer fruit to fruit`` needs two fruits seen, ``transfer orange to fruit`` a fruit
    besides the orange)."""
    seen = set(seen)
    return _differ(set(objects_named(tuple(obj), verb)) & seen, set(objects_named(tuple(target))) & seen)


def _differ(objs: set[str], targets: set[str]) -> bool:
    """True when one of ``objs`` and a different one of ``targets`` can be picked."""
    return bool(objs) and bool(targets) and len(objs | targets) > 1


def is_container(name: str) -> bool:
    """True when catalog object ``name`` is a container: it has an opening to pour or put things
    into or onto (cup, bowl, pan, plate, kettle; not the table, a board or a tray)."""
    spec = CATALOG.get(name)
    return spec is not None and spec.opening > 0


def unseen(text: str, seen: Collection[str]) -> tuple[tuple[str, ...], str] | None:
    """Where command ``text`` first names none of the ``seen`` objects (catalog names): the words
    before that phrase (its hand and verb, and its object and ``to`` when it is the target) and
    the phrase, e.g. ``(("lefthand", "transfer", "fruit", "to"), "bowl")``; ``None`` when every
    object and target phrase names a seen object, and for texts with nothing to ground (labels,
    text that does not parse). A target names nothing seen when it can only name the object
    itself (:func:`distinct_pair`)."""
    try:
        command = parse(text)
    except CommandParseError:
        return None
    if not command.actionable:
        return None
    head = (command.hand, command.verb)
    if not set(objects_named(command.object, command.verb)) & set(seen):
        return head, command.object_name  # type: ignore[return-value]
    if command.target and not distinct_pair(command.object, command.target, seen, command.verb):
        return (*head, *command.object, TARGET_MARKER), " ".join(command.target)  # type: ignore[return-value]
    return None


class GroundedGrammar:
    """The commands ``<hand> <verb> <object> [to <target>]`` made of ``words`` (a model's
    vocabulary) whose object and target name objects in ``seen``: the next words a prefix may
    take (:meth:`next_words`) and whether it may end (:meth:`may_end`).

    The object and target phrases are the seen objects' command names (``milk box`` and ``milk``
    for a seen milk box; ``table`` when the table is seen) whose words are all in ``words``; after
    a stir verb the object phrases are those that name a seen object when stirred (``coffee``
    where a cup is seen, :data:`robot_description.catalog.STIRRED_IN`). A target phrase must name
    a seen object besides the object's (:func:`distinct_pair`), and a seen container
    (:func:`is_container`) when one besides the object is seen.
    """

    def __init__(self, seen: Collection[str], words: Collection[str]):
        vocab = set(words)
        seen = set(seen)
        self.hands = tuple(h for h in HANDS if h in vocab)
        self.verbs = tuple(sorted(v for v in VERBS if v in vocab))
        self.has_target = TARGET_MARKER in vocab
        names = (tuple(n.split()) for n in (*OBJECTS_BY_COMMAND_NAME, *STIRRED_IN))
        spelt = {p for p in names if set(p) <= vocab}
        targets = sorted(p for p in spelt if set(objects_named(p)) & seen)
        self.phrases: dict[bool, tuple[tuple[str, ...], ...]] = {}
        """Stir verb or not → the object phrases that may follow it."""
        self.targets_after: dict[bool, dict[tuple[str, ...], list[tuple[str, ...]]]] = {}
        """Stir verb or not → object phrase → the target phrases that may follow it: those naming
        another seen object (:func:`distinct_pair`), only the containers among them when there are any."""
        for stir in (False, True):
            verb = STIR_VERBS[0] if stir else None
            named = {p: set(objects_named(p, verb)) & seen for p in spelt}
            self.phrases[stir] = tuple(sorted(p for p in spelt if named[p]))
            self.targets_after[stir] = {}
            for p in self.phrases[stir]:
                others = [q for q in targets if _differ(named[p], set(objects_named(q)) & seen)]
                seen_containers = {q: {o for o in objects_named(q) if o in seen and is_container(o)} for q in others}
                containers = [q for q in others if _differ(named[p], seen_containers[q])]
                self.targets_after[stir][p] = containers or others

    @property
    def empty(self) -> bool:
        """True when no command can be made (no seen object has a name the vocabulary spells)."""
        return not (self.hands and self.verbs and (self.phrases[False] or self.phrases[True]))

    def _phrase_state(self, words: Sequence[str], phrases: Sequence[tuple[str, ...]]) -> tuple[set[str], bool]:
        """After ``words`` of one of ``phrases``: the words that may follow, and whether a phrase ends here."""
        n = len(words)
        starts = [p for p in phrases if p[:n] == tuple(words)]
        return {p[n] for p in starts if len(p) > n}, any(len(p) == n for p in starts)

    def _state(self, prefix: Sequence[str]) -> tuple[set[str], bool]:
        if len(prefix) == 0:
            return set(self.hands), False
        if len(prefix) == 1:
            return (set(self.verbs), False) if prefix[0] in self.hands else (set(), False)
        if prefix[0] not in self.hands or prefix[1] not in self.verbs:
            return set(), False
        rest, stir = list(prefix[2:]), prefix[1] in STIR_VERBS
        after = self.targets_after[stir]
        if TARGET_MARKER in rest:
            k = rest.index(TARGET_MARKER)
            obj = tuple(rest[:k])
            if obj not in after:  # "to" must follow a whole object phrase
                return set(), False
            return self._phrase_state(rest[k + 1 :], after[obj])
        nxt, ends = self._phrase_state(rest, self.phrases[stir])
        to = ends and self.has_target and bool(after[tuple(rest)])
        return (nxt | {TARGET_MARKER} if to else nxt), ends

    def next_words(self, prefix: Sequence[str]) -> set[str]:
        """Words that may follow ``prefix`` (empty when the prefix is not a start of a command here)."""
        return self._state(prefix)[0]

    def may_end(self, prefix: Sequence[str]) -> bool:
        """True when ``prefix`` is a whole command here."""
        return self._state(prefix)[1]

    def accepts(self, text: str) -> bool:
        """True when ``text`` is one of this grammar's commands."""
        words = text.split()
        return all(w in self.next_words(words[:i]) for i, w in enumerate(words)) and self.may_end(words)
