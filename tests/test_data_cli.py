"""``ssomotion data``: build / info / inspect, and one-line errors with exit code 2."""

from __future__ import annotations

import json

import numpy as np

from ssomotion.cli import main
from test_data_bvh import standing_frames, write_cmu_bvh


def test_build_info_and_strict(tmp_path, capsys):
    write_cmu_bvh(tmp_path / "a.bvh", standing_frames(300))
    out = tmp_path / "corpus"
    rc = main(["data", "build", "--out", str(out), "--no-shipped", "--bvh", str(tmp_path / "a.bvh"), "--synthetic", "4",
               "--paired", "0", "--quiet"])  # fmt: skip
    text = capsys.readouterr().out
    assert rc == 0 and "walk" in text and "corpus hash" in text
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["counts"]["base"]["walk"] > 0 and manifest["counts"]["paired"] == {a: 0 for a in ("walk", "sit", "stand_up", "lie")}
    assert main(["data", "info", str(out)]) == 0
    (tmp_path / "bad.bvh").write_text("not a bvh")
    rc = main(["data", "build", "--out", str(tmp_path / "c2"), "--no-shipped", "--bvh", str(tmp_path / "bad.bvh"),
               str(tmp_path / "a.bvh"), "--synthetic", "0", "--paired", "0", "--quiet", "--strict"])  # fmt: skip
    assert rc == 2 and "bad.bvh" in capsys.readouterr().out


def test_one_line_errors_exit_2(tmp_path, capsys):
    cases = []
    (tmp_path / "x.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    cases.append((["data", "inspect", str(tmp_path / "x.bvh")], "x.bvh"))
    np.savez(tmp_path / "h.npz", poses=np.zeros((5, 156)), trans=np.zeros((5, 3)), mocap_frame_rate=np.array(30.0))
    cases.append((["data", "inspect", str(tmp_path / "h.npz")], "SMPL-H"))
    (tmp_path / "m.pkl").write_bytes(b"garbage")
    cases.append((["data", "inspect", str(tmp_path / "m.pkl")], "unreadable pickle"))
    cases.append((["data", "inspect", str(tmp_path / "none.bvh")], "no such file"))
    cases.append((["data", "build", "--out", str(tmp_path / "o"), "--model", str(tmp_path / "nomodel")], "no SMPL-X"))
    cases.append((["data", "build", "--out", str(tmp_path / "o"), "--amass", str(tmp_path / "missing")], "no such file or folder"))
    cases.append((["data", "info", str(tmp_path)], "no corpus manifest"))
    for argv, needle in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert needle in err and "\n" not in err and err.startswith("ssomotion data: error:"), (argv, err)


def test_inspect_real_format(tmp_path, capsys):
    write_cmu_bvh(tmp_path / "a.bvh", standing_frames(121))
    assert main(["data", "inspect", str(tmp_path / "a.bvh")]) == 0
    out = capsys.readouterr().out
    assert "31 frames at 30 fps" in out and "mannequin" in out
