"""The synthesis quality gates: their episodes and their scoring."""

from __future__ import annotations

from ssomotion.evaluation.gates import GATES, check_gates, gate_episodes, gates_markdown


def test_gate_episodes_are_seeded_and_cover_the_demo_room_and_the_rooms():
    a = gate_episodes(room_seeds=[80_000, 80_001])
    b = gate_episodes(room_seeds=[80_000, 80_001])
    assert a["locomotion"].digest == b["locomotion"].digest and a["sit"].digest == b["sit"].digest
    assert [e.id for e in a["locomotion"]] == ["locomotion/demo_room/00", "locomotion/cluttered_80000/00", "locomotion/cluttered_80001/00"]
    assert a["sit"].episodes[0].id == "sit/demo_room/00" and a["sit"].episodes[0].category == "sofa"
    assert all(e.instance >= 0 for e in a["sit"])  # procedural seats: their own object SDFs exist
    assert gate_episodes(room_seeds=[80_000], seed=1)["locomotion"].digest != gate_episodes(room_seeds=[80_000])["locomotion"].digest


def test_check_gates_compares_each_threshold():
    rows = check_gates({"locomotion": {"last_dist": 0.049, "contact": 0.85, "pene": 0.95},
                        "sit": {"goal_dist": 0.12, "pene_mean": 1.5}})
    got = {(r["task"], r["metric"]): r["passed"] for r in rows}
    assert got == {("locomotion", "last_dist"): True, ("locomotion", "contact"): False, ("locomotion", "pene"): True,
                   ("sit", "goal_dist"): False, ("sit", "pene_mean"): True}
    missing = check_gates({"locomotion": {"last_dist": 0.0, "contact": 1.0, "pene": 1.0}})
    assert [r["passed"] for r in missing if r["task"] == "sit"] == [None, None]
    table = gates_markdown(rows, "## gates")
    assert table.count("\n| ") == len(GATES) + 1 and "**no**" in table and "0.049" in table
