"""Text instructions -> a list of sub-tasks (action, object), rule-based and deterministic.

The paper decomposes an instruction into action-object pairs ``(a_i, o_i)``; this module
does it with rules:

1. Goals written as numbers are protected first: ``#3`` / ``object 3`` (an instance id)
   and ``2.0 1.5`` / ``(2.0, 1.5)`` / ``2, 1.5`` (a floor point x y in metres).
2. The text is split into clauses at ``, ; . ! ?``, ``then``, ``and``, ``after that``,
   ``afterwards``, ``finally``, ``next`` (not ``next to``).
3. In each clause the action is the first non-walk verb phrase of :data:`VERBS` (``go sit
   on the sofa`` is a sit), else the first walk verb; what follows it is the object phrase.
4. The object phrase loses leading prepositions and articles; ``X near / next to / by /
   beside / close to Y`` picks the X closest to Y; ``it / there / that`` refer to the
   previous clause's target; an empty phrase after sit / lie also means the previous
   object (``go to the bed and lie down``).

:func:`parse_instructions` returns :class:`Task` values whose object targets are resolved
against a scene's :class:`~ssomotion.synthesis.objects.ObjectCatalog`; an object the scene
lacks is an :class:`~ssomotion.errors.SSOMotionError` listing the objects it has, and
clauses that cannot be read are one error quoting them with what the rest was understood as
(``could not understand "fly over the moon" in "...": understood [walk -> sofa]; expected ...``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence, Union

import numpy as np

from ssomotion.body.actions import ACTIONS
from ssomotion.errors import SSOMotionError

if TYPE_CHECKING:  # the wording is checked without the scene stack (trimesh, scipy)
    from ssomotion.scene.scene import Scene
    from ssomotion.synthesis.objects import ObjectCatalog

#: Verb phrases per action (regular expressions, tried in this order at each position).
VERBS: dict[str, tuple[str, ...]] = {
    "stand_up": (r"stand\s+(?:back\s+)?up", r"get\s+(?:back\s+)?up", r"rise(?:\s+up)?", r"stand"),
    "sit": (r"sit(?:\s+(?:back\s+)?down)?", r"take\s+a\s+seat", r"have\s+a\s+seat", r"be\s+seated", r"seat\s+yourself"),
    "lie": (r"lie(?:\s+down)?", r"lay(?:\s+down)?", r"rest", r"sleep", r"recline"),
    "walk": (r"walk", r"go", r"move", r"head", r"run", r"step", r"approach", r"navigate", r"come", r"return", r"get"),
}
PRONOUNS = ("it", "there", "that", "this", "that one", "this one", "the same one", "same one", "same place", "them")
NEAR_WORDS = r"near(?:est)?(?:\s+to)?|next\s+to|close(?:st)?\s+to|beside|by|in\s+front\s+of|opposite(?:\s+to)?|facing"
_LEADING = r"(?:(?:back|over|up|down|straight|away|around|off|across)\s+)*(?:(?:on\s+to|up\s+to|over\s+to|onto|into|toward|towards|to|on|upon|in|at|from|off\s+of|off|of)\b\s*)*"
_ARTICLES = r"(?:(?:the|a|an|my|your|this|that|some)\s+)*"
_TRAILING = r"\s*(?:\b(?:for\s+a\s+(?:while|moment|bit)|for\s+.*|please|now|again|slowly|quickly|first)\b\s*)*$"
_SPLIT = re.compile(r"\s*(?:[,;!?]|\.(?!\d)|\band\s+then\b|\bthen\b|\band\b|\bafter\s+that\b|\bafterwards\b|\bfinally\b|\bnext\b(?!\s+to))\s*")
_INSTANCE = re.compile(r"(?:#\s*|\b(?:object|instance|id)\s*#?\s*)(\d+)\b")
_NUM = r"[-+]?(?:\d+(?:\.\d*)?|\.\d+)"
_POINT = re.compile(rf"\(?\s*({_NUM})\s*(?:,\s*|\s+)({_NUM})\s*\)?")
_TOKEN = re.compile(r"^(?:⟨([pi])(\d+)⟩)$")

Point = tuple[float, float]


@dataclass(frozen=True)
class ObjectRef:
    """A scene object named by an instruction.

    Attributes:
        instance: its instance id in the scene's catalog.
        category: its category (``sofa``, ``armchair``, label name for SSO objects).
        part: ``(x, y)`` a point on the object saying which part is meant (a sofa's
            cushion, a benchmark's seat); None: the part nearest where the body comes from.
    """

    instance: int
    category: str
    part: Point | None = None


Target = Union[ObjectRef, Point, None]


@dataclass(frozen=True)
class Task:
    """One sub-task of an instruction.

    Attributes:
        action: one of ``walk``, ``sit``, ``stand_up``, ``lie``.
        target: the object (:class:`ObjectRef`), a floor point ``(x, y)`` in metres, or
            None (``stand_up``).
        text: the clause it came from.
    """

    action: str
    target: Target
    text: str

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise SSOMotionError(f"task action must be one of {', '.join(ACTIONS)}, got {self.action!r}")


@dataclass(frozen=True)
class ObjectQuery:
    """An object phrase before resolution: a name, an instance id or a pronoun, optionally
    with a reference (``near``)."""

    name: str | None = None
    instance: int | None = None
    pronoun: bool = False
    near: "ObjectQuery | None" = None


class ClauseError(SSOMotionError):
    """One clause could not be read; ``expected`` says what would have been understood."""

    def __init__(self, message: str, expected: str):
        super().__init__(message)
        self.expected = expected


#: What a clause must look like, for the "could not understand" message.
EXPECTED = ('an action (walk / go, sit, lie, stand up) in every clause, e.g. "walk to the sofa, then sit on it", '
            '"go to the bed and lie down", "stand up", "walk to 2.0 1.5" or "sit on #3"')


@dataclass(frozen=True)
class Clause:
    """The syntax of one clause: its action and what it names (at most one of the two)."""

    action: str
    query: ObjectQuery | None
    point: Point | None
    text: str


# --------------------------------------------------------------------------- syntax
_VERB_RE = re.compile("|".join(rf"(?P<{a}_{i}>\b{v}\b)" for a, vs in VERBS.items() for i, v in enumerate(vs)))


def _protect(text: str) -> tuple[str, list[Point], list[int]]:
    """Replace instance ids and number pairs by tokens ``⟨iK⟩`` / ``⟨pK⟩``."""
    ids: list[int] = []
    points: list[Point] = []

    def inst(m: re.Match) -> str:
        ids.append(int(m.group(1)))
        return f" ⟨i{len(ids) - 1}⟩ "

    def point(m: re.Match) -> str:
        points.append((float(m.group(1)), float(m.group(2))))
        return f" ⟨p{len(points) - 1}⟩ "

    text = _INSTANCE.sub(inst, text)
    return _POINT.sub(point, text), points, ids


def split_clauses(text: str) -> list[str]:
    """The clauses of ``text`` (lower case, whitespace collapsed, empty ones dropped)."""
    return [c for c in (re.sub(r"\s+", " ", p).strip() for p in _SPLIT.split(text.lower())) if c]


def _object_query(phrase: str, ids: list[int]) -> ObjectQuery | None:
    phrase = re.sub(rf"^{_ARTICLES}", "", phrase.strip()).strip()
    if not phrase:
        return None
    m = _TOKEN.match(phrase)
    if m and m.group(1) == "i":
        return ObjectQuery(instance=ids[int(m.group(2))])
    if phrase in PRONOUNS:
        return ObjectQuery(pronoun=True)
    return ObjectQuery(name=phrase)


def parse_clause(clause: str, points: Sequence[Point] = (), ids: Sequence[int] = ()) -> Clause:
    """Action and object phrase of one clause (``points`` / ``ids``: the protected tokens)."""
    matches = [(m.lastgroup.rsplit("_", 1)[0], m) for m in _VERB_RE.finditer(clause)]
    if not matches:
        raise ClauseError(f"no action in {clause!r}; say walk / go, sit, lie or stand up (e.g. 'walk to the sofa, then sit on it')",
                          EXPECTED)
    action, verb = next(((a, m) for a, m in matches if a != "walk"), matches[0])
    rest = clause[verb.end():]
    if verb is not matches[0][1] and not re.sub(_TRAILING, "", rest).strip():
        # "walk to the sofa to sit": the object sits between the walk verb and the action
        rest = re.sub(r"\s*\b(?:to|and|in\s+order\s+to)\s*$", "", clause[matches[0][1].end():verb.start()])
    near = re.match(rf"^\s*(?:{NEAR_WORDS})\b", rest)
    if action == "stand_up" and verb.group(0) == "stand" and near:
        action = "walk"  # "stand next to the table": go there
    rest = re.sub(_TRAILING, "", rest)
    rest = re.sub(rf"^\s*{_LEADING}", "", rest).strip()
    m = _TOKEN.match(rest)
    if m and m.group(1) == "p":
        return Clause(action, None, points[int(m.group(2))], clause)
    parts = re.split(rf"\s*\b(?:{NEAR_WORDS})\b\s*", rest, maxsplit=1)
    if len(parts) == 2:
        head, ref = parts
        ref_q = _object_query(re.sub(rf"^{_LEADING}", "", ref), list(ids))
        head_q = _object_query(head, list(ids))
        if ref_q is None:
            raise ClauseError(f"{clause!r}: near what? name the reference object",
                              'a reference object after "near" / "next to", e.g. "sit on the chair near the table"')
        query = ref_q if head_q is None else ObjectQuery(head_q.name, head_q.instance, head_q.pronoun, near=ref_q)
    else:
        query = _object_query(rest, list(ids))
    return Clause(action, query, None, clause)


def parse_clauses(text: str) -> list[Clause]:
    """The syntax of every clause of ``text`` (no scene needed).

    Raises:
        SSOMotionError: an empty instruction, or clauses that cannot be read; the message
            quotes them, lists what the other clauses were understood as and says what
            was expected, e.g. ``could not understand "fly over the moon" in "walk to the
            sofa, then fly over the moon": understood [walk -> sofa]; expected ...``.
    """
    protected, points, ids = _protect(text)
    clauses: list[Clause] = []
    failed: list[tuple[str, ClauseError]] = []
    for c in split_clauses(protected):
        try:
            clauses.append(parse_clause(c, points, ids))
        except ClauseError as e:
            failed.append((_unprotect(c, points, ids), e))
    if failed:
        quoted = " and ".join(f'"{c}"' for c, _ in failed)
        whole = re.sub(r"\s+", " ", text).strip()
        where = "" if len(failed) == 1 and failed[0][0] == whole.lower() else f' in "{whole}"'
        understood = f"[{', '.join(describe_clause(c, points, ids) for c in clauses)}]" if clauses else "nothing"
        expected = "; ".join(dict.fromkeys(e.expected for _, e in failed))
        raise SSOMotionError(f"could not understand {quoted}{where}: understood {understood}; expected {expected}")
    if not clauses:
        raise SSOMotionError("empty instruction; say e.g. 'walk to the sofa, then sit on it'")
    return clauses


def _unprotect(text: str, points: Sequence[Point] = (), ids: Sequence[int] = ()) -> str:
    """``text`` with its ``⟨pK⟩`` / ``⟨iK⟩`` tokens written back as ``x y`` / ``#id``."""
    def back(m: re.Match) -> str:
        k = int(m.group(2))
        return f"#{ids[k]}" if m.group(1) == "i" else f"{points[k][0]:g} {points[k][1]:g}"

    return re.sub(r"\s+", " ", re.sub(r"\s*⟨([pi])(\d+)⟩\s*", lambda m: f" {back(m)} ", text)).strip()


def _describe_query(q: ObjectQuery) -> str:
    head = "it" if q.pronoun else f"#{q.instance}" if q.instance is not None else (q.name or "?")
    return head if q.near is None else f"{head} near {_describe_query(q.near)}"


def describe_clause(clause: Clause, points: Sequence[Point] = (), ids: Sequence[int] = ()) -> str:
    """``walk -> sofa``, ``sit -> it``, ``walk -> (2, 1.5)``, ``stand_up``: what a clause was read as."""
    if clause.point is not None:
        return f"{clause.action} -> ({clause.point[0]:g}, {clause.point[1]:g})"
    if clause.query is not None:
        return f"{clause.action} -> {_unprotect(_describe_query(clause.query), points, ids)}"
    return clause.action


# --------------------------------------------------------------------------- resolution
def parse_instructions(text: str, scene: Scene | ObjectCatalog | None = None,
                       origin_xy: Sequence[float] | None = None) -> list[Task]:
    """Sub-tasks of ``text`` with object targets resolved in ``scene``.

    Args:
        text: e.g. ``"walk to the sofa, then sit on it"``, ``"sit on #3"``, ``"walk to 2.0 1.5"``.
        scene: the scene (its objects, see :meth:`ObjectCatalog.build`) or a catalog;
            needed whenever the text names an object.
        origin_xy: ``(2,)`` where the body starts, metres: among several objects of a name
            without a reference the one closest to it (later clauses: to the previous
            target) is taken.

    Raises:
        SSOMotionError: an unknown action, a missing or unknown object (the message lists
        the scene's objects), a pronoun with nothing before it.
    """
    from ssomotion.synthesis.objects import ObjectCatalog, center_xy

    catalog = scene if isinstance(scene, ObjectCatalog) or scene is None else ObjectCatalog.build(scene)
    tasks: list[Task] = []
    last: Target = None
    here = None if origin_xy is None else np.asarray(origin_xy, float)[:2]
    for c in parse_clauses(text):
        if c.point is not None:
            target: Target = c.point
        elif c.query is not None:
            target = _resolve(c.query, catalog, last, here, c.text)
        elif c.action in ("sit", "lie"):
            if not isinstance(last, ObjectRef):
                raise SSOMotionError(f"{c.text!r}: {c.action} on what? name the object (e.g. '{c.action} on the sofa')")
            target = last
        else:
            target = None
        if c.action == "walk" and target is None:
            raise SSOMotionError(f"{c.text!r}: walk where? name an object or a point x y in metres")
        if c.action in ("sit", "lie") and not isinstance(target, ObjectRef):
            raise SSOMotionError(f"{c.text!r}: {c.action} needs an object, got the point {target}")
        tasks.append(Task(c.action, target, c.text))
        if target is not None:
            last = target
            here = np.asarray(target, float) if not isinstance(target, ObjectRef) else center_xy(catalog.get(target.instance))
    return tasks


def _resolve(q: ObjectQuery, catalog: ObjectCatalog | None, last: Target, here, text: str) -> Target:
    if q.pronoun:
        if last is None:
            raise SSOMotionError(f"{text!r}: 'it' / 'there' refers to nothing before it; name the object")
        return last
    if catalog is None:
        raise SSOMotionError(f"{text!r} names an object; give the scene to find it in")
    if q.instance is not None:
        o = catalog.get(q.instance)
        return ObjectRef(o.instance, o.category)
    near = None
    if q.near is not None and q.near.name is not None:
        near = q.near.name  # a name: the closest (object, reference) pair wins
    elif q.near is not None:
        ref = _resolve(q.near, catalog, last, here, text)
        if not isinstance(ref, ObjectRef):
            raise SSOMotionError(f"{text!r}: the reference after 'near' must be an object")
        near = catalog.get(ref.instance)
    o = catalog.find(q.name, near=near, origin_xy=here)
    return ObjectRef(o.instance, o.category)
