"""``ssomotion cost`` (the paper's cost ablation) and ``ssomotion bench synthesis``."""

from __future__ import annotations

import json

import pytest

from ssomotion.cli import main


def test_cost_json_reproduces_the_papers_table(capsys):
    assert main(["cost", "--preset", "paper", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(res) == {"neither", "triplane_only", "reduction_only", "both", "params"}
    assert res["both"] == pytest.approx(0.49, rel=0.25)  # the target: within 25 %
    for key, paper in (("neither", 20783.78), ("triplane_only", 421.73), ("reduction_only", 21.21)):
        assert paper / 10 < res[key] < paper * 10  # same order of magnitude
    assert res["neither"] > res["triplane_only"] > res["reduction_only"] > res["both"]
    assert res["params"]["total"] > res["params"]["base"] > 0


@pytest.mark.slow
def test_bench_synthesis_json(tmp_path, capsys, tiny_ckpt):
    ckpt = tiny_ckpt
    assert main(["bench", "synthesis", "--checkpoint", str(ckpt), "--repeats", "1", "--long-steps", "3", "--json"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(res) >= {"round_ms_3", "round_ms_50", "round_ms_20", "rtf_50", "round_ms_50_via_model", "round_ms_50_unguided", "round_ms_50_walk"}
    assert res["round_ms_50"] > res["round_ms_3"] > 0 and res["rtf_50"] > 0
