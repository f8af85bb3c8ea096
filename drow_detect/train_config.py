"""Typed configuration of `drow-train` (defaults equal the shipped ``config/train.yaml``)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, model_validator

from drow_detect.yaml_config import FrozenConfig, load_config, repo_config_dir


class OptimiserConfig(FrozenConfig):
    """AdaDelta as in the paper (rho 0.95, eps 1e-7); Adam as an option."""

    name: Literal["adadelta", "adam"] = "adadelta"
    lr: float = Field(1.0, gt=0)
    """Learning rate (AdaDelta's is a scale on its own step, 1.0 as in the paper)."""
    rho: float = Field(0.95, gt=0, lt=1)
    eps: float = Field(1e-7, gt=0)
    weight_decay: float = Field(0.0, ge=0)
    schedule: Literal["constant", "cosine"] = "constant"
    """constant: lr throughout (the paper); cosine: lr decays along a half cosine over the
    configured epochs x batches to `final_lr_factor` x lr (a resumed run keeps the curve when its
    epochs are the same)."""
    final_lr_factor: float = Field(0.01, ge=0, le=1)
    """The cosine schedule's last learning rate as a share of lr."""


class RealDataConfig(FrozenConfig):
    """Real recordings of a stationary robot in the training mix (`drow_detect.real_windows`):
    labelled windows inside each file's region, static-structure background everywhere."""

    files: tuple[str, ...] = ()
    """Stationary-robot MCAP recordings to train on: labelled (with a region) or unlabelled."""
    val_files: tuple[str, ...] = ()
    """Real recordings whose windows give a second validation loss (a tuning file, never a
    validation-only one); the best checkpoint then minimises the mean of both losses."""
    topics: dict[str, str] = {}
    """The LaserScan topic to read, per file of `files` / `val_files` that has several (e.g. the
    CARMEN corridor's /RAWLASER1); a file with one scan topic needs no entry."""
    share: float = Field(0.25, ge=0, le=1)
    """Share of each batch's object windows, and of its background windows, drawn from the real
    windows (the rest: from `train_data`)."""
    hard_negative_share: float = Field(0.5, ge=0, le=1)
    """Share of the real background draws picked in proportion to the model's object
    probability (mined hard negatives: wall ends, door frames, furniture legs); the rest uniform."""
    hard_negative_every: int = Field(5, ge=1)
    """Re-mine the hard negatives with the current model every this many epochs."""
    fragment_share: float = Field(0.0, ge=0, le=1)
    """Share of the real background draws cut into fragments (`fragment_windows`): real
    structure seen through gaps, as clutter and furniture legs look from a moving robot."""
    decimate: tuple[Annotated[int, Field(ge=2, le=8)], ...] = ()
    """Each real training scan also enters at every k-th beam, once per factor k here
    (`Scan.decimated`): as a laser k times coarser sees it, where a person
    keeps 1/k of the returns, as one k times as far would. The validation files are not."""
    static_tolerance_m: float = Field(0.08, gt=0)
    """A reading within this (+ 1 % of the range) of its beam's median is static structure."""
    static_clear_m: float = Field(0.6, gt=0)
    """A static beam is background only if no moving return lies within this distance."""
    min_static_share: float = Field(0.5, gt=0, le=1)
    """A beam must read its median in this share of the scans to have a trusted background."""

    @model_validator(mode="after")
    def _topics_name_files(self) -> "RealDataConfig":
        unknown = sorted(set(self.topics) - set(self.files) - set(self.val_files))
        if unknown:
            raise ValueError(f"real.topics names files that are in neither real.files nor "
                             f"real.val_files: {unknown}")
        return self


class DistillConfig(FrozenConfig):
    """Keep a teacher's answers on the simulated windows while fine-tuning on real ones
    (learning without forgetting): the fine-tuned model should not unlearn the simulator."""

    teacher: str | None = None
    """Checkpoint whose class probabilities the simulated windows of every batch are pulled
    towards (e.g. the model `init_weights` starts from); None: off."""
    weight: float = Field(1.0, ge=0)
    """Weight of the distillation term (T^2 KL(teacher || student)) against the class NLL."""
    temperature: float = Field(2.0, gt=0)
    """Softmax temperature T of both sides (> 1 softens them, so the teacher's ranking of the
    unlikely classes counts too)."""


class TrainConfig(FrozenConfig):
    """What to train on and how: data, batches, augmentation, budget, checkpoints."""

    train_data: tuple[str, ...] = ("out/data3/train",)
    """DROW split folders, recordings or MCAP logs with annotations to train on."""
    val_data: tuple[str, ...] = ("out/data3/val",)
    """Validation data (evaluated after every epoch)."""
    detector_config: str = "config/detector.yaml"
    """Detector config (classes, cutout, network, voting) the model is built and saved with."""
    seed: int = 0
    epochs: int = Field(40, ge=1)
    batches_per_epoch: int = Field(200, ge=1)
    batch_size: int = Field(1024, ge=1)
    """Windows per batch (the paper: 1024)."""
    object_fraction: float = Field(0.3, ge=0, le=1)
    """Share of each batch drawn from object windows, so batches always hold enough of them."""
    flip: bool = True
    """Random left-right flip of window and target (dx negated)."""
    target_noise: float = Field(0.05, ge=0)
    """Std of the multiplicative noise on the offset targets: (dx, dy) * (1 + N(0, s^2))."""
    offset_weight: float = Field(1.0, ge=0)
    """Weight of the offset RMSE against the class NLL in the loss."""
    optimiser: OptimiserConfig = OptimiserConfig()
    window_dtype: Literal["float32", "float16"] = "float32"
    """How training windows are held in memory; float16 halves it (a temporal model's windows
    are T times larger) at a rounding of at most 1/2048 of H, far below the scanner's noise;
    batches are computed in float32 either way."""
    val_max_windows: int = Field(200_000, ge=1)
    """Cap on validation windows (a fixed random subset) to keep validation quick."""
    num_threads: int = Field(0, ge=0)
    """torch intra-op threads; 0 keeps torch's default."""
    init_weights: str | None = None
    """Start from this checkpoint's weights (fine-tuning; its network must match
    `detector_config`'s); None: the paper's initialisation."""
    real: RealDataConfig = RealDataConfig()
    distill: DistillConfig = DistillConfig()


def default_train_config_path() -> Path:
    return repo_config_dir() / "train.yaml"


def load_train_config(path: str | Path | None = None) -> TrainConfig:
    """Read a training config (default: the shipped ``config/train.yaml``)."""
    return load_config(TrainConfig, path or default_train_config_path())
