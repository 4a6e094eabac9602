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
                        "sit": {"surface_dist": 0.12, "pene_mean": 1.5}})
    got = {(r["task"], r["metric"]): r["passed"] for r in rows}
    assert got == {("locomotion", "last_dist"): True, ("locomotion", "contact"): False, ("locomotion", "pene"): True,
                   ("sit", "surface_dist"): False, ("sit", "pene_mean"): True}
    missing = check_gates({"locomotion": {"last_dist": 0.0, "contact": 1.0, "pene": 1.0}})
    assert [r["passed"] for r in missing if r["task"] == "sit"] == [None, None]
    table = gates_markdown(rows, "## gates")
    assert table.count("\n| ") == len(GATES) + 1 and "**no**" in table and "0.049" in table


def test_evaluate_gates_command_writes_the_gate_table(tmp_path, capsys):
    """`ssomotion evaluate gates` runs the gate episodes through the evaluation and scores
    them (a random tiny model fails the gates: exit code 1, and says which)."""
    import json

    from synth_helpers import tiny_checkpoint
    from ssomotion.cli import main

    ckpt = tiny_checkpoint(tmp_path / "tiny.pt")
    out = tmp_path / "gates"
    code = main(["evaluate", "gates", "--rooms", "1", "--episodes", "1", "--samples", "1", "--steps", "2",
                 "--extra-rounds", "0", "--checkpoint", str(ckpt), "--quiet", "-o", str(out)])
    text = capsys.readouterr().out
    data = json.loads((out / "gates.json").read_text())
    assert code == (0 if data["passed"] else 1) and data["rooms"] == 1
    assert {(r["task"], r["metric"]) for r in data["gates"]} == {(g.task, g.metric) for g in GATES}
    assert all(r["value"] is not None for r in data["gates"])
    assert (out / "gates.md").read_text() in text and (out / "results.json").is_file()
