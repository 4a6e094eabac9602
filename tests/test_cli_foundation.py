"""The foundation commands end to end: scene generate / voxelize, triplane, demo, bench; bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from ssomotion.cli import main
from ssomotion.occupancy import PLANES, load_occupancy
from ssomotion.semantics.vocab import GLOBAL


@pytest.fixture(scope="module")
def demo_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("demo")
    assert main(["scene", "generate", "--kind", "demo", "-o", str(d)]) == 0
    assert main(["scene", "voxelize", str(d / "demo_room.ply"), "-o", str(d / "demo.npz")]) == 0
    return d


def test_voxelize_writes_sso_and_official(demo_files, tmp_path):
    occ = load_occupancy(demo_files / "demo.npz")
    assert len(occ) > 50_000 and set(np.unique(occ.label)) >= {GLOBAL.id_of("floor"), GLOBAL.id_of("sofa"), GLOBAL.id_of("chair")}
    out = tmp_path / "official" / "compact_occ.npy"
    assert main(["scene", "voxelize", str(demo_files / "demo.npz"), "--vocab", "global", "-o", str(out)]) == 0
    back = load_occupancy(out, "global")
    np.testing.assert_array_equal(back.index, occ.index)
    np.testing.assert_array_equal(back.label, occ.label)


@pytest.mark.slow
def test_triplane_cli_npz_and_sheet(demo_files, tmp_path):
    sheet, npz = tmp_path / "sheet.png", tmp_path / "maps.npz"
    rc = main(["triplane", str(demo_files / "demo.npz"), "--pelvis", "-0.3", "-0.25", "0.93", "--heading", "30",
               "-o", str(sheet), "--npz", str(npz)])
    assert rc == 0
    with np.load(npz) as z:
        for p in PLANES:
            shape = (101, 101) if p in ("down", "up") else (81, 101)
            assert z[f"{p}_depth"].shape == shape and z[f"{p}_rgb"].shape == shape + (3,) and z[f"{p}_label"].shape == shape
        assert tuple(z["label_names"]) == GLOBAL.names
        assert z["heading"] == pytest.approx(30.0)
        np.testing.assert_allclose(z["pelvis"], [-0.3, -0.25, 0.93])
        assert (z["down_label"] == GLOBAL.id_of("floor")).mean() > 0.3  # standing on the floor
    img = np.asarray(Image.open(sheet).convert("RGB"))
    assert img.shape[0] > 1000 and img.std() > 20  # a real picture, not a blank page


def test_triplane_on_a_scene_file_voxelises_on_the_fly(demo_files, tmp_path):
    npz = tmp_path / "m.npz"
    assert main(["triplane", str(demo_files / "demo_room.ply"), "--pelvis", "0", "0", "0.93", "--npz", str(npz)]) == 0
    ref = tmp_path / "r.npz"
    assert main(["triplane", str(demo_files / "demo.npz"), "--pelvis", "0", "0", "0.93", "--npz", str(ref), "--method", "dense"]) == 0
    with np.load(npz) as a, np.load(ref) as b:
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k])


@pytest.mark.slow
def test_demo_command(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--no-synthesis", "--no-view"]) == 0
    out = capsys.readouterr().out
    assert "contact sheet" in out and (tmp_path / "triplane_sheet.png").is_file()
    assert (tmp_path / "demo_room_sso.npz").is_file() and (tmp_path / "triplane_maps.npz").is_file()


def _run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "ssomotion", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("make_input,expect", [
    (lambda d: d / "missing.ply", "no such file"),
    (lambda d: _write(d / "trunc.ply", b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\n"
                      b"property float y\nproperty float z\nelement face 10\nproperty list uchar int vertex_indices\nend_header\n\x00\x00"), "trunc.ply"),
    (lambda d: _write(d / "noface.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "noface.obj"),
    (lambda d: _write(d / "nan.obj", b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"), "nan.obj"),
    (lambda d: _write(d / "bad.npz", b"not a zip"), "bad.npz"),
])
@pytest.mark.slow
def test_bad_input_one_line_exit_2_no_output(tmp_path, make_input, expect):
    src = make_input(tmp_path)
    out = tmp_path / "out.npz"
    r = _run("scene", "voxelize", str(src), "-o", str(out))
    assert r.returncode == 2, r.stderr
    lines = [l for l in r.stderr.splitlines() if l.strip() and not l.startswith("warning")]
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".out.npz*"))


@pytest.mark.slow
def test_unknown_format_and_bad_values(tmp_path, demo_files):
    r = _run("scene", "voxelize", str(demo_files / "demo_room.ply"), "--format", "weird", "-o", str(tmp_path / "o.npz"))
    assert r.returncode == 2 and "invalid choice" in r.stderr
    r = _run("scene", "voxelize", str(demo_files / "demo_room.ply"), "--voxel", "-1", "-o", str(tmp_path / "o.npz"))
    assert r.returncode == 2 and "--voxel" in r.stderr
    r = _run("triplane", str(demo_files / "demo.npz"), "--pelvis", "0", "0", "nan", "--npz", str(tmp_path / "m.npz"))
    assert r.returncode == 2 and "pelvis" in r.stderr and not (tmp_path / "m.npz").exists()


def test_far_pelvis_gives_empty_maps(demo_files, tmp_path):
    npz = tmp_path / "far.npz"
    assert main(["triplane", str(demo_files / "demo.npz"), "--pelvis", "500", "500", "1", "--npz", str(npz)]) == 0
    with np.load(npz) as z:
        assert all(not z[f"{p}_label"].any() for p in PLANES)


@pytest.mark.slow
def test_bench_triplane_json_line(capsys):
    assert main(["bench", "triplane", "--json", "--poses", "2", "--repeats", "1", "--mesh-faces", "20000"]) == 0
    res = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert set(res) >= {"fast_ms", "dense_ms", "ratio", "identical", "voxelize_s"}
    assert res["identical"] is True and res["ratio"] > 1


def _write(path, data: bytes):
    path.write_bytes(data)
    return path
