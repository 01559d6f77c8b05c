"""Command words → primitive plans: the verb lexicon, hand → arms, object words → catalog objects.

The mapping is static (it needs no scene): :func:`map_command` turns a parsed command into a
:class:`CommandPlan` (primitive, arms, catalog candidates for object and target) or raises
:class:`Refusal` with the reason. Grounding the candidates in what perception sees happens in the
executor when the command starts.
"""

from __future__ import annotations

from dataclasses import dataclass

from robot_description.catalog import CATALOG, STIR_VERBS, objects_named
from v2c_common.language import Command

VERB_PRIMITIVE: dict[str, str] = {
    **dict.fromkeys(("take", "get", "lift"), "take"),
    **dict.fromkeys(("reach", "search"), "reach"),
    **dict.fromkeys(("carry", "move", "shift"), "carry"),
    **dict.fromkeys(("place", "put"), "place"),
    **dict.fromkeys(("release", "drop"), "release"),
    **dict.fromkeys(("pour", "sprinkle"), "pour"),
    "transfer": "transfer",
    **dict.fromkeys(STIR_VERBS, "stir"),
    **dict.fromkeys(("cut", "split"), "cut"),
    **dict.fromkeys(("hold", "squeeze"), "hold"),
    **dict.fromkeys(("push", "close"), "push"),
    "retract": "retract",
}
"""IIT-V2C verb (and synonyms) → primitive name. ``close`` pushes a door or lid shut; ``squeeze``
holds with the grasp synergy; ``drop`` opens the hand. Verbs absent here (open, turn, fry, cook,
crack, scoop, smear, spread, peel, pull, flip, throw, grind, shake, melt, wipe, wash, ...) have
no primitive and are refused."""

NEEDS_TARGET = frozenset({"pour", "transfer"})
"""Primitives that need a target; without ``to <target>`` it is the nearest container seen."""
CONTAINERS: tuple[str, ...] = tuple(
    n
    for n, spec in CATALOG.items()
    if "contain" in spec.parts.values() and n not in ("spoon", "kettle", "bottle", "milk box")
)
"""Catalog objects that can receive a pour or a transfer (open containers)."""
ONE_HAND = frozenset({"pour", "stir", "cut", "push"})
"""Primitives that act with one hand (``bothhand`` is refused for them)."""
HAND_SIDES: dict[str, tuple[str, ...]] = {"righthand": ("right",), "lefthand": ("left",), "bothhand": ("left", "right")}
"""Hand word → arms."""


class Refusal(Exception):
    """A command the executor will not act on; the message is the reason."""


@dataclass(frozen=True)
class CommandPlan:
    """A command mapped to a primitive.

    Attributes:
        command: the parsed command.
        primitive: primitive name (a key of :data:`v2c_executor.primitives.PRIMITIVES`).
        sides: the arms that act (``"left"``/``"right"``).
        objects: catalog names the object words may mean (e.g. ``fruit`` → apple, orange, lemon).
        targets: catalog names the target words may mean (empty without target).
    """

    command: Command
    primitive: str
    sides: tuple[str, ...]
    objects: tuple[str, ...]
    targets: tuple[str, ...] = ()


def catalog_names(words: tuple[str, ...], verb: str | None = None) -> tuple[str, ...]:
    """Catalog objects that object words name (:func:`robot_description.catalog.objects_named`;
    a stir verb's content names the container it is stirred in). Raises :class:`Refusal` if none."""
    names = objects_named(words, verb)
    if not names:
        raise Refusal(f"no object model for {' '.join(words)!r}")
    return names


def map_command(command: Command) -> CommandPlan:
    """Map a parsed command to a primitive plan.

    Raises:
        Refusal: non-actionable label, verb without primitive, missing target, two hands for a
            one-hand primitive, or object / target words that name no known object.
    """
    if not command.actionable:
        raise Refusal(f"not actionable: {command.reason}")
    primitive = VERB_PRIMITIVE.get(command.verb or "")
    if primitive is None:
        raise Refusal(f"no primitive for the verb {command.verb!r}")
    if command.hand == "bothhand" and primitive in ONE_HAND:
        raise Refusal(f"{primitive} is a one-hand primitive; use righthand or lefthand")
    objects = catalog_names(command.object, command.verb)
    targets = catalog_names(command.target) if command.target else ()
    if primitive in NEEDS_TARGET and not targets:
        targets = tuple(c for c in CONTAINERS if c not in objects)
    return CommandPlan(command, primitive, HAND_SIDES[command.hand], objects, targets)  # type: ignore[index]
