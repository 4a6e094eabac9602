"""Instructions -> sub-tasks: the rule-based parser and the object resolution."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ssomotion.errors import SSOMotionError
from ssomotion.scene.rooms import DEMO_STAND_POSE, demo_room
from ssomotion.scene.scene import SceneObject
from ssomotion.semantics.vocab import GLOBAL
from ssomotion.synthesis.instructions import ObjectRef, Task, parse_clauses, parse_instructions, split_clauses
from ssomotion.synthesis.objects import ObjectCatalog

START = DEMO_STAND_POSE[:2]
SOFA, COFFEE, ARM_W, ARM_E, SHELF, BED, CABINET, DINING = 1, 2, 3, 4, 5, 6, 7, 8
DINING_CHAIRS = (9, 10, 11, 12)


@lru_cache(maxsize=1)
def catalog() -> ObjectCatalog:
    return ObjectCatalog.build(demo_room())


def parse(text: str):
    return [(t.action, t.target.instance if isinstance(t.target, ObjectRef) else t.target)
            for t in parse_instructions(text, catalog(), origin_xy=START)]


def box(instance, category, label, lo, hi):
    return SceneObject(instance, category, GLOBAL.id_of(label), np.array([lo, hi], float))


# --------------------------------------------------------------------------- the examples
def test_walk_then_sit_on_it():
    tasks = parse_instructions("walk to the sofa, then sit on it", catalog())
    assert [t.action for t in tasks] == ["walk", "sit"]
    assert tasks[0].target == tasks[1].target == ObjectRef(SOFA, "sofa")
    assert tasks[0].text == "walk to the sofa" and tasks[1].text == "sit on it"
    assert all(isinstance(t, Task) for t in tasks)


def test_sit_on_the_chair_near_the_table():
    ((action, inst),) = parse("sit on the chair near the table")
    assert action == "sit" and inst in DINING_CHAIRS


def test_go_to_the_bed_and_lie_down():
    assert parse("go to the bed and lie down") == [("walk", BED), ("lie", BED)]


def test_stand_up_and_walk_to_the_door():
    objects = list(catalog()) + [box(50, "door", "door", (2.9, -2.4, 0), (3.0, -1.6, 2.1))]
    tasks = parse_instructions("stand up and walk to the door", ObjectCatalog(objects))
    assert [(t.action, t.target) for t in tasks] == [("stand_up", None), ("walk", ObjectRef(50, "door"))]


def test_a_missing_object_lists_what_the_scene_has():
    with pytest.raises(SSOMotionError) as e:
        parse("stand up and walk to the door")
    msg = str(e.value)
    assert "'door'" in msg and "sofa (#1)" in msg and "chair (#9, #10, #11, #12)" in msg and "bed (#6)" in msg


# --------------------------------------------------------------------------- explicit goals
@pytest.mark.parametrize("text, point", [
    ("walk to 2.0 1.5", (2.0, 1.5)),
    ("walk to (2.0, 1.5)", (2.0, 1.5)),
    ("go to 2, 1.5", (2.0, 1.5)),
    ("move to -1.25 -0.5", (-1.25, -0.5)),
    ("head to ( .5 , -2 )", (0.5, -2.0)),
])
def test_points(text, point):
    assert parse(text) == [("walk", point)]


def test_points_and_objects_mix_and_there_refers_to_a_point():
    assert parse("walk to 1 2. then walk to the bed, then go to -1.5 0.5 and walk back there") == [
        ("walk", (1.0, 2.0)), ("walk", BED), ("walk", (-1.5, 0.5)), ("walk", (-1.5, 0.5))]


@pytest.mark.parametrize("text", ["sit on #3", "sit on object 3", "sit on instance #3", "take a seat on # 3"])
def test_instance_ids(text):
    assert parse(text) == [("sit", ARM_W)]


def test_unknown_instance_id_is_an_error_listing_objects():
    with pytest.raises(SSOMotionError, match=r"no object #99; it has .*sofa \(#1\)"):
        parse("sit on #99")


# --------------------------------------------------------------------------- phrasing
@pytest.mark.parametrize("text, expected", [
    ("Walk to the couch.", [("walk", SOFA)]),
    ("move over to the settee", [("walk", SOFA)]),
    ("head towards the bookcase", [("walk", SHELF)]),
    ("go to the cupboard", [("walk", CABINET)]),
    ("approach the dining table", [("walk", DINING)]),
    ("walk to the coffee table", [("walk", COFFEE)]),
    ("sit down on the couch", [("sit", SOFA)]),
    ("have a seat on the sofa", [("sit", SOFA)]),
    ("go sit on the sofa", [("sit", SOFA)]),
    ("walk to the sofa to sit", [("sit", SOFA)]),
    ("lay down on the mattress", [("lie", BED)]),
    ("rest on the bed for a while", [("lie", BED)]),
    ("sleep on the bed", [("lie", BED)]),
    ("get up", [("stand_up", None)]),
    ("stand", [("stand_up", None)]),
    ("stand up from the armchair", [("stand_up", ARM_E)]),
    ("stand next to the bookshelf", [("walk", SHELF)]),
    ("walk next to the bed", [("walk", BED)]),
    ("go to the big blue sofa", [("walk", SOFA)]),
    ("walk to the beds", [("walk", BED)]),
    ("walk to the sofa and then sit down", [("walk", SOFA), ("sit", SOFA)]),
    ("walk to the bed. after that, lie down on it", [("walk", BED), ("lie", BED)]),
    ("walk to the bed; lie on that", [("walk", BED), ("lie", BED)]),
    ("first walk to the sofa, next sit on it, finally stand up", [("walk", SOFA), ("sit", SOFA), ("stand_up", None)]),
])
def test_phrasings(text, expected):
    assert parse(text) == expected


def test_near_prefers_the_closest_pair():
    # dining chairs tuck under the dining table; the armchairs stand by the coffee table
    assert parse("sit on the chair near the coffee table")[0][1] in (ARM_W, ARM_E)
    assert parse("sit on the chair next to the dining table")[0][1] in DINING_CHAIRS
    assert parse("walk to the chair by the bed") == [("walk", 10)]
    assert parse("walk to the bed, then sit on the chair closest to it")[1][1] == 10


def test_among_several_the_one_nearest_the_body_or_the_previous_target_wins():
    # the east armchair is the one next to the start pose
    assert parse("sit on the armchair") == [("sit", ARM_E)]
    tasks = parse_instructions("walk to the bookshelf, then sit on the armchair", catalog(), origin_xy=START)
    assert tasks[1].target.instance == ARM_W  # nearer the bookshelf


def test_tiers_category_then_label_then_synonym():
    c = catalog()
    assert {o.instance for o in c.candidates("chair")} == set(DINING_CHAIRS)
    assert {o.instance for o in c.candidates("armchair")} == {ARM_W, ARM_E}
    assert {o.instance for o in c.candidates("table")} == {COFFEE, DINING}
    assert {o.instance for o in c.candidates("seat")} >= {SOFA, ARM_W, ARM_E, *DINING_CHAIRS}
    assert {o.instance for o in c.candidates("chair", broad=True)} == {ARM_W, ARM_E, *DINING_CHAIRS}


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("text, match", [
    ("dance on the table", 'could not understand "dance on the table": understood nothing; expected an action'),
    ("", "empty instruction"),
    ("sit down", "sit on what"),
    ("walk", "walk where"),
    ("sit on it", "refers to nothing"),
    ("lie on 1.0 2.0", "needs an object"),
    ("walk to the chair near", 'could not understand "walk to the chair near": .*expected a reference object'),
    ("walk to the piano", "has no 'piano'"),
])
def test_errors(text, match):
    with pytest.raises(SSOMotionError, match=match):
        parse(text)


def test_an_unreadable_clause_says_what_was_understood_and_what_was_not():
    text = "walk to the sofa, then fly over the moon"
    with pytest.raises(SSOMotionError) as e:
        parse(text)
    msg = str(e.value)
    assert msg.startswith(f'could not understand "fly over the moon" in "{text}": understood [walk -> sofa]; expected ')
    assert "walk / go, sit, lie, stand up" in msg and "\n" not in msg
    # every unreadable clause is named; points and ids are quoted as written, other clauses summarised
    with pytest.raises(SSOMotionError) as e:
        parse_clauses("walk to 2.0 1.5 and then fly, swim to #3, sit on it, then stand up")
    assert str(e.value).startswith('could not understand "fly" and "swim to #3" in "walk to 2.0 1.5 and then fly, '
                                   'swim to #3, sit on it, then stand up": understood [walk -> (2, 1.5), sit -> it, stand_up]; ')


def test_objects_need_a_scene_points_do_not():
    assert [(t.action, t.target) for t in parse_instructions("walk to 1 2")] == [("walk", (1.0, 2.0))]
    with pytest.raises(SSOMotionError, match="give the scene"):
        parse_instructions("walk to the sofa")


def test_syntax_only():
    clauses = parse_clauses("go to the bed and lie down")
    assert [(c.action, c.query.name if c.query else None) for c in clauses] == [("walk", "bed"), ("lie", None)]
    assert split_clauses("Walk to 2.0, then sit. Next to") == ["walk to 2.0", "sit", "next to"]


def test_sso_objects_resolve_by_label_names():
    from ssomotion.occupancy import voxelize

    occ_catalog = ObjectCatalog.build(None, voxelize(demo_room()))
    tasks = parse_instructions("walk to the couch and sit on it, then lie on the bed", occ_catalog)
    assert [t.target.category for t in tasks] == ["sofa", "sofa", "bed"]


# --------------------------------------------------------------------------- property test
WALK_VERBS = ("walk to", "go to", "move to", "head to", "head over to", "walk over to", "go back to", "approach")
SIT_VERBS = ("sit on", "sit down on", "take a seat on", "have a seat on", "go sit on")
LIE_VERBS = ("lie on", "lie down on", "lay on", "lay down on", "rest on")
STAND_VERBS = ("stand up", "get up", "stand")
NAMES = {SOFA: ("sofa", "couch", "settee"), BED: ("bed", "mattress"), SHELF: ("bookshelf", "shelf", "bookcase"),
         COFFEE: ("coffee table",), DINING: ("dining table",), CABINET: ("cabinet", "cupboard")}
SEATS = (SOFA,)
BEDS = (BED, SOFA)
JOINERS = (", then ", " and ", ". ", "; ", ", ", " and then ", " then ", ", after that ", ". finally ")


@st.composite
def instruction(draw):
    parts, expected, last = [], [], None
    for _ in range(draw(st.integers(1, 5))):
        kind = draw(st.sampled_from(["walk", "sit", "lie", "stand_up", "pronoun"]))
        if kind == "pronoun" and last is None:
            kind = "walk"
        if kind == "walk":
            inst = draw(st.sampled_from(sorted(NAMES)))
            text = f"{draw(st.sampled_from(WALK_VERBS))} the {draw(st.sampled_from(NAMES[inst]))}"
        elif kind in ("sit", "lie"):
            inst = draw(st.sampled_from(SEATS if kind == "sit" else BEDS))
            verbs = SIT_VERBS if kind == "sit" else LIE_VERBS
            text = f"{draw(st.sampled_from(verbs))} {draw(st.sampled_from(['the', 'a']))} {draw(st.sampled_from(NAMES[inst]))}"
        elif kind == "pronoun":
            kind = "sit" if last in SEATS else "walk"
            inst = last
            text = ("sit on " if kind == "sit" else "walk to ") + draw(st.sampled_from(["it", "that", "it again"]))
        else:
            inst, text = None, draw(st.sampled_from(STAND_VERBS))
        if draw(st.booleans()):
            text = text.capitalize()
        parts.append(text)
        expected.append((kind, inst))
        last = inst if inst is not None else last
    joiners = [draw(st.sampled_from(JOINERS)) for _ in parts[1:]]
    return "".join(p + j for p, j in zip(parts, joiners + [""])), expected


@settings(max_examples=150, deadline=None)
@given(instruction())
def test_generated_instructions(case):
    text, expected = case
    assert parse(text) == expected


@settings(max_examples=50, deadline=None)
@given(st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3)), st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3)),
       st.sampled_from(["{x} {y}", "({x}, {y})", "{x}, {y}", "( {x} {y} )"]))
def test_generated_points(x, y, form):
    assert parse("walk to " + form.format(x=x, y=y) + ", then stand up") == [("walk", (x, y)), ("stand_up", None)]
