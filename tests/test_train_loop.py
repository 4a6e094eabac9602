"""Training: the joint-hint masking, loss going down, resume, Ctrl-C, the CLI."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ssomotion.model.inputs import ModelInput
from ssomotion.body.model import default_body_model
from ssomotion.cli import main
from ssomotion.model.checkpoint import read_checkpoint
from ssomotion.model.config import PRESETS, ModelConfig, replace
from ssomotion.model.denoiser import SSOMotionModel
from ssomotion.model.diffusion import GaussianDiffusion
from ssomotion.semantics.table import default_table
from ssomotion.train import loop
from ssomotion.train.loop import TrainConfig, train
from ssomotion.train.masking import HISTORY_FRAMES, random_joint_hint
from ssomotion.train.synthetic import SyntheticCorpus



def tiny() -> ModelConfig:
    return ModelConfig(denoiser=replace(PRESETS["small"], latent=64, ff=128, layers=2), preset="tiny")


@pytest.fixture(scope="module")
def body():
    return default_body_model()


@pytest.fixture(scope="module")
def corpus(body) -> SyntheticCorpus:
    return SyntheticCorpus(32, seed=0, body=body)


def test_synthetic_items_have_exactly_the_corpus_keys(corpus):
    item = corpus[0]
    planes = ("neg_x", "pos_x", "neg_y", "pos_y", "down")
    expect = {"motion", "joints", "action", "scene_valid", "dir_hint", "goal"} | {f"{p}_{c}" for p in planes for c in ("depth", "rgb", "label")}
    assert set(item) == expect
    assert item["motion"].shape == (30, 69) and item["joints"].shape == (30, 22, 3) and item["dir_hint"].shape == (66,)
    assert item["down_rgb"].shape == (101, 101, 3) and item["pos_x_label"].shape == (81, 101)
    assert abs(item["joints"][0, 0]).max() < 1e-5  # canonical: pelvis of frame 0 at the origin
    assert {float(corpus[i]["scene_valid"]) for i in range(8)} == {0.0, 1.0}


def test_joint_hint_masking():
    joints = torch.randn(600, 30, 22, 3) + 5
    hint, mask = random_joint_hint(joints, torch.Generator().manual_seed(0))
    assert torch.equal(hint, joints * mask[..., None])
    full_first = mask[:, 0].all(-1)
    full_history = mask[:, :HISTORY_FRAMES].all(-1).all(-1)
    plain = ~full_first
    # one joint on 1 .. 29 frames for the samples without a full-body frame
    per_joint = mask[plain].sum(1)
    assert ((per_joint > 0).sum(-1) == 1).all()
    assert per_joint.max() <= 29 and per_joint.sum(-1).min() >= 1
    # the three cases, about 1/3 each
    for frac in (plain.float().mean(), (full_first & ~full_history).float().mean(), full_history.float().mean()):
        assert 0.25 < frac < 0.42


@pytest.mark.slow
def test_a_few_steps_reduce_the_loss(corpus, body, tmp_path):
    torch.manual_seed(0)
    diffusion = GaussianDiffusion()
    batch = {k: torch.as_tensor(v) for k, v in torch.utils.data.default_collate([corpus[i] for i in range(16)]).items()}
    t = torch.randint(0, 1000, (16,), generator=torch.Generator().manual_seed(1))
    noise = torch.randn(16, 30, 69, generator=torch.Generator().manual_seed(2))

    def eval_loss(model: SSOMotionModel) -> float:
        model.eval()
        with torch.no_grad():
            cond = model.encode_conditions(ModelInput.from_batch(batch))
            return diffusion.training_losses(model, batch["motion"], cond, t, body.joints, noise=noise)["loss"].mean().item()

    cfg = TrainConfig(stage="base", steps=40, batch_size=8, lr=2e-3, save_every=40, seed=0)
    torch.manual_seed(cfg.seed)
    model0 = SSOMotionModel(tiny())  # the run's initial weights (same seed, same order)
    before = eval_loss(model0)
    res = train(corpus, tmp_path, cfg, default_table(), body, model_cfg=tiny(), progress=False)
    ckpt = read_checkpoint(res.checkpoint)
    trained = SSOMotionModel(ckpt.model_cfg)
    trained.load_state_dict(ckpt.model_state)
    assert res.step == 40 and ckpt.step == 40
    assert eval_loss(trained) < 0.7 * before


def test_resume_continues_the_step_count(corpus, body, tmp_path):
    cfg = TrainConfig(stage="base", steps=4, batch_size=8, lr=1e-3, save_every=2, ema_decay=0.9)
    first = train(corpus, tmp_path, cfg, default_table(), body, model_cfg=tiny(), progress=False)
    assert first.step == 4 and read_checkpoint(first.checkpoint).ema_state is not None
    more = train(corpus, tmp_path, replace(cfg, steps=7), default_table(), body, resume=first.checkpoint, progress=False)
    ckpt = read_checkpoint(more.checkpoint)
    assert more.step == 7 and ckpt.step == 7
    assert ckpt.optimizer_state["state"][0]["step"].item() == 7  # the optimizer continued too
    rows = (tmp_path / "losses.csv").read_text().splitlines()
    assert rows[0] == "step,loss,running" and [int(r.split(",")[0]) for r in rows[1:]] == list(range(1, 8))


def test_ctrl_c_saves_and_returns(corpus, body, tmp_path, monkeypatch):
    calls = {"n": 0}
    real = loop.train_step

    def interrupt_at_3(*a, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(*a, **kw)

    monkeypatch.setattr(loop, "train_step", interrupt_at_3)
    res = train(corpus, tmp_path, TrainConfig(stage="base", steps=10, batch_size=8, save_every=100), default_table(), body, model_cfg=tiny(), progress=False)
    assert res.interrupted and res.step == 2 and read_checkpoint(tmp_path / "last.pt").step == 2


@pytest.mark.slow
def test_control_stage_from_base(corpus, body, tmp_path):
    base = train(corpus, tmp_path / "base", TrainConfig(stage="base", steps=2, batch_size=8), default_table(), body, model_cfg=tiny(), progress=False)
    ctrl = train(corpus, tmp_path / "ctrl", TrainConfig(stage="control", steps=2, batch_size=8, lr=1e-5), default_table(), body,
                 base_checkpoint=base.checkpoint, progress=False)  # fmt: skip
    ckpt = read_checkpoint(ctrl.checkpoint)
    assert ckpt.stage == "control" and ckpt.model_cfg.control and ckpt.model_cfg.denoiser == tiny().denoiser
    assert ckpt.table["encoder"] == "minilm" and ckpt.body_model.startswith("built-in mannequin")
    assert any(k.startswith("control.correlation.scene.encoder") for k in ckpt.model_state)
    with pytest.raises(Exception, match="base checkpoint"):
        train(corpus, tmp_path / "x", TrainConfig(stage="control", steps=1, batch_size=8), default_table(), body, progress=False)


@pytest.mark.slow
def test_cli_train_base_then_control(tmp_path, capsys):
    out = tmp_path / "run"
    common = ["--corpus", "synthetic:16", "--batch-size", "8", "--quiet", "--save-every", "2"]
    assert main(["train", "base", "--preset", "small", "--steps", "2", "-o", str(out), *common]) == 0
    assert main(["train", "base", "--steps", "3", "-o", str(out), "--resume", *common]) == 0
    assert read_checkpoint(out / "last.pt").step == 3
    assert main(["train", "base", "--preset", "paper", "--steps", "4", "-o", str(out), "--resume", *common]) == 2
    assert "model dimensions differ" in capsys.readouterr().err
    assert main(["train", "control", "--base", str(out / "last.pt"), "--steps", "1", "-o", str(tmp_path / "c"), *common]) == 0
    assert read_checkpoint(tmp_path / "c" / "last.pt").stage == "control"


@pytest.mark.slow
def test_a_tiny_model_overfits_a_tiny_batch(corpus, body):
    """The loss on one fixed batch (fixed timesteps and noise) drops by 10x."""
    torch.manual_seed(0)
    diffusion = GaussianDiffusion()
    batch = {k: torch.as_tensor(v) for k, v in torch.utils.data.default_collate([corpus[i] for i in range(4)]).items()}
    t = torch.randint(0, 1000, (4,), generator=torch.Generator().manual_seed(1))
    noise = torch.randn(4, 30, 69, generator=torch.Generator().manual_seed(2))
    model = SSOMotionModel(tiny())
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=2e-3)

    def loss() -> torch.Tensor:
        return diffusion.training_losses(model, batch["motion"], ModelInput.from_batch(batch), t, body.joints, noise=noise)["loss"].mean()

    first = loss().item()
    for _ in range(300):
        opt.zero_grad()
        value = loss()
        value.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        assert loss().item() < first / 10


@pytest.mark.slow
def test_ddp_two_cpu_processes_gloo(tmp_path):
    """`torchrun --nproc_per_node 2` runs the same training command data-parallel on the
    gloo backend: rank 0 writes the checkpoint and log, the two processes end in sync
    (checked inside the loop), and the global batch is split between them."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    torchrun = Path(sys.executable).with_name("torchrun")
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [str(torchrun), "--nproc_per_node", "2", "--master_port", str(29500 + os.getpid() % 1000), "-m", "ssomotion",
           "train", "base", "--corpus", "synthetic:16", "--preset", "small", "--steps", "3", "--batch-size", "4",
           "--threads", "1", "--quiet", "--save-every", "3", "-o", str(out)]
    run = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    ckpt = read_checkpoint(out / "last.pt")
    assert ckpt.step == 3 and ckpt.stage == "base"
    rows = (out / "losses.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3]  # written once (rank 0), not twice
    bad = subprocess.run([*cmd[:-2], "--batch-size", "3", "-o", str(tmp_path / "odd")], env=env, capture_output=True, text=True, timeout=600)
    assert bad.returncode != 0 and "does not split evenly over 2 processes" in bad.stderr


def test_train_plot_draws_the_runs_loss_curves(tmp_path, capsys):
    """`ssomotion train plot` reads runs' losses.csv (a resumed run's repeated steps count
    once) and writes a PNG; a file that is not a loss log is one clear error."""
    from PIL import Image

    from ssomotion.train.curves import read_losses

    run = tmp_path / "base"
    run.mkdir()
    (run / "losses.csv").write_text("step,loss,running\n1,1.0,1.0\n2,0.5,0.9\n2,0.4,0.8\n3,0.2,0.7\n")
    steps, loss, _ = read_losses(run / "losses.csv")
    assert steps.tolist() == [1, 2, 3] and loss.tolist() == [1.0, 0.4, 0.2]
    assert main(["train", "plot", str(run), "-o", str(tmp_path / "curves.png")]) == 0
    img = np.asarray(Image.open(tmp_path / "curves.png").convert("L"))
    assert img.shape[0] > 200 and img.std() > 5  # a drawn figure, not a blank canvas
    (tmp_path / "bad.csv").write_text("hello\nworld\n")
    assert main(["train", "plot", str(tmp_path / "bad.csv"), "-o", str(tmp_path / "x.png")]) == 2
    assert "bad.csv" in capsys.readouterr().err and not (tmp_path / "x.png").exists()


def test_sigterm_saves_and_returns_like_ctrl_c(corpus, body, tmp_path, monkeypatch):
    """A real SIGTERM to the process (kill, pre-emption; a background run ignores SIGINT)
    stops training at a step boundary with the checkpoint saved, and the handler is restored."""
    import os
    import signal

    calls = {"n": 0}
    real = loop.train_step

    def terminate_at_3(*a, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            os.kill(os.getpid(), signal.SIGTERM)
        return real(*a, **kw)

    before = signal.getsignal(signal.SIGTERM)
    monkeypatch.setattr(loop, "train_step", terminate_at_3)
    res = train(corpus, tmp_path, TrainConfig(stage="base", steps=10, batch_size=8, save_every=100), default_table(), body, model_cfg=tiny(), progress=False)
    assert res.interrupted and res.step in (2, 3) and read_checkpoint(tmp_path / "last.pt").step == res.step
    assert signal.getsignal(signal.SIGTERM) == before
