"""Configuration of the SSOMotion model, its diffusion and its scene guidance.

Every number of the paper / official code lives here once, as a default of a frozen
dataclass; modules read them from their config and never repeat them as literals.

Motion layout (the 69-number vector per frame): global orient axis-angle (3), 21 body
joints axis-angle (63), translation (3); 30 frames at 30 fps.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, is_dataclass, replace
from typing import Any, Mapping

from ssomotion.errors import ValueRangeError

from ssomotion.conventions import (  # noqa: F401 - the shared facts, re-exported for the model's modules
    ACTIONS, DEFAULT_STEPS, FOOT_JOINTS, FPS, MOTION_DIM, POSE_DIM, ROUND_FRAMES, TRANSL,
)
from ssomotion.conventions import NUM_BODY_JOINTS as NUM_JOINTS

HINT_DIM = NUM_JOINTS * 3  # 66: one xyz per body joint
NUM_FRAMES = ROUND_FRAMES


@dataclass(frozen=True)
class SceneEncoderConfig:
    """Scene comprehension: tri-plane RGB-Depth-Semantic maps -> scene tokens.

    Attributes:
        reduced_dim: C_l, the shared Linear(C_h -> C_l) applied to the label table.
        growth: a shared encoder's final width is ``growth x`` its input channels
            (official: semantics 16 -> 256, depth 1 -> 16, colour 3 -> 48).
        num_tokens: scene / direction tokens (the latent is reshaped to num_tokens x latent/num_tokens).
        semantic_share, depth_share, color_share: fraction of the latent each modality's
            vector takes (1/2, 1/4, 1/4 -> 256 / 128 / 128 for latent 512).
        side_plane_fraction: each x plane (neg_x, pos_x) takes 1/8 of its modality's share.
        yz_plane_fraction: each y plane (neg_y, pos_y) and the down map take 1/4.
        depth_sigma: sigma of the Gaussian depth activation exp(-d^2 / (2 sigma^2)), metres.
        color_scale: RGB is divided by this (uint8 -> [0, 1]).
        dim_reduction: False runs the encoder on the full C_h table (the paper's ablation).
    """

    reduced_dim: int = 16
    growth: int = 16
    num_tokens: int = 8
    semantic_share: float = 1 / 2
    depth_share: float = 1 / 4
    color_share: float = 1 / 4
    side_plane_fraction: float = 1 / 8
    yz_plane_fraction: float = 1 / 4
    depth_sigma: float = 1.0
    color_scale: float = 255.0
    dim_reduction: bool = True


@dataclass(frozen=True)
class DenoiserConfig:
    """The MDM-style transformer (base) and its ControlNet-style copy (control branch).

    Attributes:
        latent: token width; ff: feed-forward width; layers, heads, dropout, activation as
            in ``nn.TransformerEncoderLayer``.
        attention_heads / attention_dropout: of the goal-directed correlation (4, 0.1).
        base_joint_hint: the base takes the masked joint hint too (the paper trains the base
            "with action labels and masked human joints"; the official base MDM ignores them).
    """

    latent: int = 512
    ff: int = 1024
    layers: int = 8
    heads: int = 4
    dropout: float = 0.1
    activation: str = "gelu"
    attention_heads: int = 4
    attention_dropout: float = 0.1
    base_joint_hint: bool = True
    num_frames: int = NUM_FRAMES
    motion_dim: int = MOTION_DIM
    num_actions: int = len(ACTIONS)
    max_timesteps: int = 5000  # rows of the sinusoidal table (official max_len)

    def __post_init__(self) -> None:
        if self.latent % self.heads or self.latent % 8 or self.latent % self.attention_heads:
            raise ValueRangeError(f"denoiser latent {self.latent} must divide by heads ({self.heads}) and by 8")


#: The paper's model and a CPU-sized one; one code path for both.
PRESETS: dict[str, DenoiserConfig] = {
    "paper": DenoiserConfig(latent=512, ff=1024, layers=8, heads=4, dropout=0.1),
    "small": DenoiserConfig(latent=256, ff=512, layers=4, heads=4, dropout=0.1),
}


@dataclass(frozen=True)
class ModelConfig:
    """The whole network: denoiser (+ control branch when ``control``) and scene encoder.

    Attributes:
        preset: name of the denoiser preset it came from (informational).
        control: build the control branch (scene, direction and joint hints).
        control_init: ``copy`` (ControlNet: the control stack starts as a copy of the
            trained base) or ``random`` (official: freshly initialised).
        table_dim: C_h, the label table's embedding width (384 MiniLM, 512 CLIP).
        num_classes: rows of the label table (the global vocabulary).
    """

    denoiser: DenoiserConfig = field(default_factory=DenoiserConfig)
    scene: SceneEncoderConfig = field(default_factory=SceneEncoderConfig)
    control: bool = False
    control_init: str = "copy"
    preset: str = "paper"
    table_dim: int = 384
    num_classes: int = 137

    def __post_init__(self) -> None:
        if self.control_init not in ("copy", "random"):
            raise ValueRangeError(f"control_init must be 'copy' or 'random', got {self.control_init!r}")

    @classmethod
    def from_preset(cls, name: str, **kw: Any) -> "ModelConfig":
        if name not in PRESETS:
            raise ValueRangeError(f"unknown model preset {name!r}; choose one of {', '.join(PRESETS)}")
        return cls(denoiser=PRESETS[name], preset=name, **kw)


@dataclass(frozen=True)
class DiffusionConfig:
    """Gaussian diffusion as in MDM: x0 prediction, fixed small (posterior) variance.

    Attributes:
        steps: T; schedule: ``cosine`` (Nichol & Dhariwal, s = 0.008) or ``linear``.
        lambda_vel: weight of the joint-velocity MSE (joints by forward kinematics).
        lambda_transl: weight of the extra translation MSE.
        lambda_foot: weight of MDM's foot-contact loss (0 = off, the official setting):
            the predicted velocity of each foot joint (SMPL-X 7, 8, 10, 11) on the frames
            where that joint stands still in the data (slower than ``foot_contact_speed``),
            so a planted foot stays planted instead of sliding.
        foot_contact_speed: a data foot joint slower than this is in contact, m/s.
        max_beta: clip of the cosine schedule's betas.
    """

    steps: int = 1000
    schedule: str = "cosine"
    cosine_s: float = 0.008
    max_beta: float = 0.999
    lambda_vel: float = 1.0
    lambda_transl: float = 1.0
    lambda_foot: float = 0.0
    foot_contact_speed: float = 0.2

    def __post_init__(self) -> None:
        if self.lambda_vel < 0 or self.lambda_transl < 0 or self.lambda_foot < 0:
            raise ValueRangeError(f"loss weights must be >= 0, got vel {self.lambda_vel}, transl {self.lambda_transl}, foot {self.lambda_foot}")
        if self.schedule not in ("cosine", "linear"):
            raise ValueRangeError(f"noise schedule must be 'cosine' or 'linear', got {self.schedule!r}")


@dataclass(frozen=True)
class SamplerConfig:
    """Reverse process.

    Attributes:
        steps: respaced number of denoising steps (1000, 100, 50, 20, ...).
        method: ``ddpm`` (ancestral, fixed small variance, the official sampler) or ``ddim``.
        eta: DDIM stochasticity (0 = deterministic).
        inpaint_min_t: known frames are written into the predicted x0 while t >= this.
    """

    steps: int = DEFAULT_STEPS
    method: str = "ddpm"
    eta: float = 0.0
    inpaint_min_t: int = 50

    def __post_init__(self) -> None:
        if self.method not in ("ddpm", "ddim"):
            raise ValueRangeError(f"sampler method must be 'ddpm' or 'ddim', got {self.method!r}")
        if self.steps < 1:
            raise ValueRangeError(f"sampler steps must be >= 1, got {self.steps}")


@dataclass(frozen=True)
class TermWeights:
    """Weights of the guidance terms for one action (0 = term off)."""

    hint: float = 0.0
    xy_hint: float = 0.0
    smoothness: float = 0.0
    skating: float = 0.0
    penetration: float = 0.0
    foot_contact: float = 0.0


#: Where the guidance gradient is taken (:attr:`GuidanceConfig.via`).
GUIDANCE_VIA = ("x0", "model", "x")


@dataclass(frozen=True)
class GuidanceConfig:
    """DIP scene guidance during denoising (official ``SceneDiffusion``).

    One gradient step per denoising step on the posterior mean: ``x -= scale * var * grad``
    with ``var`` the posterior variance floored at ``min_variance``, for ``t >= min_t``.
    ``scale = scale_numerator / (most hinted frames of any joint)`` (1 frame when no hint).

    Attributes:
        weights: per action (``ACTIONS`` order) term weights.
        via: ``model`` differentiates the terms on the model's x0 prediction from the mean at
            the next timestep (official DIP; an extra denoiser forward + backward per step);
            ``x0`` differentiates them on this step's x0 prediction and steps the mean by
            that gradient (default: no extra model pass, ~3x faster rounds on the CPU);
            ``x`` applies them to the (noisy) mean itself.
        final_iterations: guidance steps on the finished sample at the variance floor
            (OmniControl runs many in its last steps; DIP none): they pull the clean motion
            onto its hints and out of the scene, which one step per denoising step on a
            model that re-predicts x0 each step barely does.
        max_step: each guidance step is clipped to this much per motion number (m or rad;
            0 = no clip): the terms' weights (e.g. lie hint 1e2) were set for the official
            losses, and unclipped they can throw a body metres in one step.
        step_actions: the actions whose samples get the per-denoising-step guidance (official:
            all). Ours: not walks -- on the shipped model a walk's per-step guidance changed
            nothing measurable (gate foot contact 0.958 without it vs 0.959 with it, goal
            distance 0.024 m both, foot lock on; 4 rooms x 2 samples) and cost 45 % of a
            walk round; walks keep the ``final_iterations`` on the finished sample.
    """

    weights: tuple[TermWeights, ...] = (
        TermWeights(hint=1.0, xy_hint=1.0, skating=1e-2, foot_contact=1e-1),  # walk
        TermWeights(hint=1.0, xy_hint=1.0, smoothness=1e-3, skating=3e-4, penetration=1e3),  # sit
        TermWeights(hint=1.0, xy_hint=1.0, smoothness=1e-3, skating=3e-4, penetration=1e3),  # stand_up
        TermWeights(hint=1e2, xy_hint=1.0, smoothness=1e-3, penetration=1e2),  # lie
    )
    smoothness_acc_tol: float = 50.0  # m/s^2
    skating_vel_tol: float = 0.5  # m/s
    penetration_tol: float = 0.0  # m
    foot_contact_tol: float = 0.01  # m
    min_t: int = 10
    min_variance: float = 0.01
    scale_numerator: float = 20.0
    via: str = "x0"
    final_iterations: int = 16
    max_step: float = 0.06
    step_actions: tuple[str, ...] = ("sit", "stand_up", "lie")
    fps: int = FPS

    def __post_init__(self) -> None:
        if len(self.weights) != len(ACTIONS):
            raise ValueRangeError(f"guidance needs one weight set per action ({len(ACTIONS)}), got {len(self.weights)}")
        bad = [a for a in self.step_actions if a not in ACTIONS]
        if bad:
            raise ValueRangeError(f"guidance step_actions must be some of {', '.join(ACTIONS)}, got {list(self.step_actions)}")
        if self.via not in GUIDANCE_VIA:
            raise ValueRangeError(f"guidance via must be one of {', '.join(GUIDANCE_VIA)}, got {self.via!r}")

    def for_action(self, action: int | str) -> TermWeights:
        return self.weights[ACTIONS.index(action) if isinstance(action, str) else int(action)]


# ---------------------------------------------------------------------------- (de)serialise
def to_dict(cfg: Any) -> dict:
    """A config dataclass as plain JSON-ready data (nested dataclasses and tuples to lists)."""
    return asdict(cfg)


def from_dict(cls: type, data: Mapping[str, Any]) -> Any:
    """Rebuild a (nested) config dataclass from :func:`to_dict` output; unknown keys are errors."""
    if not is_dataclass(cls):
        raise TypeError(cls)
    known = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(known)
    if unknown:
        raise ValueRangeError(f"{cls.__name__}: unknown settings {sorted(unknown)}")
    kwargs = {}
    for name, value in data.items():
        ftype = known[name].type
        kwargs[name] = _coerce(ftype, value)
    return cls(**kwargs)


_NESTED = {"DenoiserConfig": DenoiserConfig, "SceneEncoderConfig": SceneEncoderConfig, "TermWeights": TermWeights}


def _coerce(ftype: Any, value: Any) -> Any:
    name = ftype if isinstance(ftype, str) else getattr(ftype, "__name__", "")
    for key, cls in _NESTED.items():
        if name == key:
            return from_dict(cls, value)
        if key in name and "tuple" in name:
            return tuple(from_dict(cls, v) for v in value)
    if isinstance(value, list):
        return tuple(value)
    return value


__all__ = [
    "ACTIONS", "MOTION_DIM", "POSE_DIM", "TRANSL", "NUM_JOINTS", "HINT_DIM", "NUM_FRAMES", "FPS", "FOOT_JOINTS",
    "SceneEncoderConfig", "DenoiserConfig", "PRESETS", "ModelConfig", "DiffusionConfig", "SamplerConfig",
    "TermWeights", "GuidanceConfig", "to_dict", "from_dict", "replace",
]
