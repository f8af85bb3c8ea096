"""Training of the DROW network: windows and targets from annotated scans, loss, AdaDelta loop.

The loss is the paper's: negative log-likelihood of the softmax over (background, classes) plus
the RMSE of the offsets, counted only for windows near an object. Batches are sampled so that a
fixed share comes from object windows; windows are flipped left-right at random (dx negated) and
offset targets get small multiplicative noise. Each epoch ends with a validation pass and
checkpoints (`last.pt`, `best.pt` by validation loss); `train_state.pt` allows resuming.
Fine-tuning on real windows may also keep a teacher's class probabilities on the simulated windows
of each batch (`distill`: learning without forgetting, Li and Hoiem 2016).
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from drow_detect.checkpoint import load_checkpoint, save_checkpoint
from drow_detect.config import DetectorConfig, load_detector_config
from drow_detect.cutout import scan_cutouts, temporal_windows
from drow_detect.data.mcap_io import McapLog
from drow_detect.data.sources import annotated_inputs, annotated_scans, mcap_folder
from drow_detect.network import build_network, own_class_offsets, split_outputs
from drow_detect.real_windows import real_windows
from drow_detect.targets import window_targets
from drow_detect.train_config import OptimiserConfig, TrainConfig

log = logging.getLogger(__name__)


@dataclass
class WindowSet:
    """All training windows of some annotated scans with their labels and offset targets."""

    windows: np.ndarray  # (M, n), or (M, T, n) for a temporal model; float32 or float16
    labels: np.ndarray  # (M,) int64, 0 = background, 1 + k = classes[k]
    offsets: np.ndarray  # (M, 2) float32, (dx, dy); zero for background
    n_scans: int

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    def class_counts(self, classes: tuple[str, ...]) -> dict[str, int]:
        counts = np.bincount(self.labels, minlength=1 + len(classes))
        return {"background": int(counts[0]), **{c: int(counts[1 + k])
                                                 for k, c in enumerate(classes)}}


def build_windows(sources: Iterable[str | Path], config: DetectorConfig,
                  progress: bool = False, dtype: str = "float32") -> WindowSet:
    """Cut every annotated scan of `sources` into windows with labels and offsets.

    Windows centred on a no-return beam are left out when the detector skips them at inference
    (`voting.skip_no_return`), so training sees what inference runs on. A temporal model
    (`temporal.scans` > 1) gets (T, n) windows from each scan and its re-projected past scans.
    """
    wins, labs, offs = [], [], []
    n_scans = 0
    radius = config.labels.radius
    temporal = config.temporal.scans > 1
    for source in sources:
        _refuse_region_logs(Path(source))
        it = (annotated_inputs(source, config) if temporal
              else ((scan, ann, None) for scan, ann in annotated_scans(source)))
        for scan, ann, ch in tqdm(it, desc=f"windows {Path(source).name}", unit="scan",
                                  disable=not progress, leave=False):
            w = (temporal_windows(ch, scan.angle_increment, config.cutout) if temporal
                 else scan_cutouts(scan, config.cutout))
            r = scan.filled(config.cutout.padding_depth)
            lab, off = window_targets(r, scan.angles, ann, config.classes, radius)
            keep = scan.valid if config.voting.skip_no_return else slice(None)
            wins.append(w[keep].astype(dtype, copy=False))
            labs.append(lab[keep])
            offs.append(off[keep].astype(np.float32))
            n_scans += 1
    if not n_scans:
        raise ValueError(f"no annotated scans in {list(map(str, sources))}")
    return WindowSet(np.concatenate(wins), np.concatenate(labs), np.concatenate(offs), n_scans)


def _refuse_region_logs(path: Path) -> None:
    """A log whose labels are complete only inside a region must not be cut over the whole
    scan: its unlabelled people outside would become background."""
    logs = ([path] if path.suffix == ".mcap" else
            mcap_folder(path) if path.is_dir() else [])
    for f in logs:
        if f.is_file() and McapLog(f).region() is not None:
            raise ValueError(f"{f}: its labels are complete only inside /ground_truth/region; "
                             f"train on it through real.files (drow_detect.real_windows), not "
                             f"train_data or val_data")


def drow_loss(out: torch.Tensor, labels: torch.Tensor, offsets: torch.Tensor, n_classes: int,
              offset_weight: float = 1.0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, nll, rmse): class NLL over all windows + RMSE of offsets over object windows
    (with per-class offsets, those of the window's labelled class)."""
    logits, pred = split_outputs(out, n_classes)
    pred = own_class_offsets(pred, labels)
    nll = F.cross_entropy(logits, labels)
    fg = labels > 0
    if bool(fg.any()):
        rmse = torch.sqrt(F.mse_loss(pred[fg], offsets[fg]) + 1e-12)
    else:
        rmse = torch.zeros((), dtype=out.dtype, device=out.device)
    return nll + offset_weight * rmse, nll, rmse


def distillation_loss(student: torch.Tensor, teacher: torch.Tensor, n_classes: int,
                      temperature: float) -> torch.Tensor:
    """T^2 KL(teacher || student) of the class softmaxes at temperature T, mean over windows
    (Hinton et al.'s scaling keeps its gradients the size of the NLL's at any T)."""
    s_logits, _ = split_outputs(student, n_classes)
    t_logits, _ = split_outputs(teacher, n_classes)
    log_s = F.log_softmax(s_logits / temperature, dim=1)
    log_t = F.log_softmax(t_logits / temperature, dim=1)
    return temperature ** 2 * F.kl_div(log_s, log_t, reduction="batchmean", log_target=True)


def make_optimiser(model: torch.nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    o = cfg.optimiser
    if o.name == "adadelta":
        return torch.optim.Adadelta(model.parameters(), lr=o.lr, rho=o.rho, eps=o.eps,
                                    weight_decay=o.weight_decay)
    return torch.optim.Adam(model.parameters(), lr=o.lr, eps=o.eps, weight_decay=o.weight_decay)


def learning_rate(o: OptimiserConfig, step: int, total_steps: int) -> float:
    """The learning rate of batch `step` (0-based) of `total_steps` under `o.schedule`."""
    if o.schedule == "constant" or total_steps <= 1:
        return o.lr
    frac = min(max(step / (total_steps - 1), 0.0), 1.0)
    return o.lr * (o.final_lr_factor + (1.0 - o.final_lr_factor) * 0.5 * (1.0 + math.cos(math.pi * frac)))


def fragment_windows(win: np.ndarray, rng: np.random.Generator, keep: tuple[int, int] = (1, 8),
                     gaps: tuple[int, int] = (3, 12)) -> np.ndarray:
    """Background windows (..., n) seen through gaps, in place: each keeps the samples within a
    random run around its centre (1-8 samples either side) and reads no return (+1, the far
    clamp) elsewhere, either everywhere (half of them: an isolated fragment, as a chair leg or a
    wall end looks in clutter) or over one to three random gaps of 3-12 samples (isolated too
    where the gaps all fall on the kept run). A window's
    own beam is never blanked, so it stays a window of a returned beam. Real structure cut this
    way stays background: it teaches that a leg-sized piece of static structure is not a leg.
    +1 is "no return" only for centred, clamped windows (the default cutout; `train` checks)."""
    n = win.shape[-1]
    c = n // 2
    idx = np.arange(n)
    gaps = (min(gaps[0], n), min(gaps[1], n))
    for k in range(win.shape[0]):
        lo = c - int(rng.integers(keep[0], keep[1] + 1))
        hi = c + int(rng.integers(keep[0], keep[1] + 1))
        if rng.random() < 0.5:
            blank = (idx < lo) | (idx > hi)
        else:
            blank = np.zeros(n, dtype=bool)
            for _ in range(int(rng.integers(1, 4))):
                w = int(rng.integers(gaps[0], gaps[1] + 1))
                start = int(rng.integers(0, n - w + 1))
                blank[start:start + w] = True
            blank[lo:hi + 1] = False
            if not blank.any():  # the gaps fell on the kept run: isolate it instead
                blank = (idx < lo) | (idx > hi)
        win[k, ..., blank] = 1.0
    return win


class BatchSampler:
    """Draws batches with a fixed share of object windows, flips and target noise applied.

    With a second, real window set (`real`, `RealDataConfig.share`), that share of the object
    draws and of the background draws comes from it; of its background draws, the share
    `hard_negative_share` is picked in proportion to `hard_weights` (mined hard negatives).
    """

    def __init__(self, data: WindowSet, cfg: TrainConfig, rng: np.random.Generator,
                 real: WindowSet | None = None) -> None:
        self.data, self.cfg, self.rng, self.real = data, cfg, rng, real
        self.fg = np.flatnonzero(data.labels > 0)
        self.bg = np.flatnonzero(data.labels == 0)
        if len(self.fg) == 0:
            raise ValueError("training data has no windows near an annotated object")
        if len(self.bg) == 0:
            raise ValueError("training data has no background windows")
        self.real_fg = np.flatnonzero(real.labels > 0) if real is not None else np.zeros(0, int)
        self.real_bg = np.flatnonzero(real.labels == 0) if real is not None else np.zeros(0, int)
        self.hard_p: np.ndarray | None = None

    def set_hard_weights(self, weights: np.ndarray) -> None:
        """Weights (one per real background window, >= 0) of the hard-negative draws."""
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != self.real_bg.shape or not np.isfinite(w).all() or (w < 0).any():
            raise ValueError(f"hard-negative weights must be {self.real_bg.shape} finite "
                             f"values >= 0, got {w.shape}")
        self.hard_p = w / w.sum() if w.sum() > 0 else None

    @property
    def n_from_train_data(self) -> int:
        """How many windows of each batch come from `train_data` (the first ones; then real)."""
        n_fg = int(round(self.cfg.batch_size * self.cfg.object_fraction))
        return (self._counts(n_fg, self.real_fg)[0]
                + self._counts(self.cfg.batch_size - n_fg, self.real_bg)[0])

    def _counts(self, n: int, pool: np.ndarray) -> tuple[int, int]:
        """(from train_data, from real) of n draws."""
        n_real = int(round(n * self.cfg.real.share)) if len(pool) else 0
        return n - n_real, n_real

    def sample(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        cfg, rng = self.cfg, self.rng
        n_fg = int(round(cfg.batch_size * cfg.object_fraction))
        fg_sim, fg_real = self._counts(n_fg, self.real_fg)
        bg_sim, bg_real = self._counts(cfg.batch_size - n_fg, self.real_bg)
        idx = np.concatenate([rng.choice(self.fg, fg_sim), rng.choice(self.bg, bg_sim)])
        win = self.data.windows[idx].astype(np.float32)  # a copy, in float32
        lab = self.data.labels[idx]
        off = self.data.offsets[idx].copy()
        if fg_real or bg_real:
            n_hard = int(round(bg_real * cfg.real.hard_negative_share)) if self.hard_p is not None else 0
            ridx = np.concatenate([rng.choice(self.real_fg, fg_real) if fg_real else
                                   np.zeros(0, np.int64),
                                   rng.choice(self.real_bg, bg_real - n_hard),
                                   rng.choice(self.real_bg, n_hard, p=self.hard_p)
                                   if n_hard else np.zeros(0, np.int64)]).astype(np.int64)
            real = self.real
            assert real is not None
            rwin = real.windows[ridx].astype(np.float32)
            if cfg.real.fragment_share > 0:
                bg = np.flatnonzero(real.labels[ridx] == 0)
                cut = bg[rng.random(len(bg)) < cfg.real.fragment_share]
                if len(cut):
                    rwin[cut] = fragment_windows(rwin[cut], rng)
            win = np.concatenate([win, rwin])
            lab = np.concatenate([lab, real.labels[ridx]])
            off = np.concatenate([off, real.offsets[ridx]])
        if cfg.flip:
            flip = rng.random(len(lab)) < 0.5
            win[flip] = win[flip][..., ::-1]  # along the samples (of every channel)
            off[flip, 0] *= -1.0
        if cfg.target_noise > 0:
            off *= (1.0 + cfg.target_noise * rng.standard_normal((len(lab), 1))).astype(np.float32)
        return torch.from_numpy(win), torch.from_numpy(lab), torch.from_numpy(off)


@torch.no_grad()
def object_probability(model: torch.nn.Module, windows: np.ndarray, n_classes: int,
                       chunk: int = 16384) -> np.ndarray:
    """1 - p(background) of every window (the model in eval mode): mines hard negatives."""
    model.eval()
    out = np.empty(len(windows))
    for start in range(0, len(windows), chunk):
        x = torch.from_numpy(windows[start:start + chunk].astype(np.float32, copy=False))
        logits, _ = split_outputs(model(x), n_classes)
        out[start:start + chunk] = 1.0 - torch.softmax(logits, 1)[:, 0].double().numpy()
    return out


@torch.no_grad()
def evaluate_windows(model: torch.nn.Module, data: WindowSet, n_classes: int, offset_weight: float,
                     idx: np.ndarray, chunk: int = 8192) -> dict[str, float]:
    """Validation loss terms and window accuracies on the windows `idx` of `data`."""
    model.eval()
    tot = nll_sum = sq_sum = 0.0
    n_fg = correct = fg_found = 0
    for start in range(0, len(idx), chunk):
        j = idx[start:start + chunk]
        out = model(torch.from_numpy(data.windows[j].astype(np.float32, copy=False)))
        lab = torch.from_numpy(data.labels[j])
        off = torch.from_numpy(data.offsets[j])
        logits, pred = split_outputs(out, n_classes)
        pred = own_class_offsets(pred, lab)
        nll_sum += float(F.cross_entropy(logits, lab, reduction="sum"))
        fg = lab > 0
        sq_sum += float(((pred[fg] - off[fg]) ** 2).sum())
        n_fg += int(fg.sum())
        guess = logits.argmax(1)
        correct += int((guess == lab).sum())
        fg_found += int((guess[fg] > 0).sum())
    nll = nll_sum / max(len(idx), 1)
    rmse = math.sqrt(sq_sum / max(2 * n_fg, 1))
    tot = nll + offset_weight * rmse
    return {"loss": tot, "nll": nll, "rmse": rmse, "accuracy": correct / max(len(idx), 1),
            "object_recall": fg_found / max(n_fg, 1)}


STATE_FILE = "train_state.pt"


def _selection_loss(entry: dict) -> float:
    """What `best.pt` minimises: the validation loss, averaged with the real one if any."""
    if "val_real" in entry:
        return 0.5 * (entry["val"]["loss"] + entry["val_real"]["loss"])
    return entry["val"]["loss"]


def _real_sets(cfg: TrainConfig, det_cfg: DetectorConfig, progress: bool
               ) -> tuple[WindowSet | None, WindowSet | None]:
    """The real training and validation window sets of `cfg.real` (None where none given)."""
    r = cfg.real
    out: list[WindowSet | None] = []
    for files, what in ((r.files, "training"), (r.val_files, "validation")):
        if not files:
            out.append(None)
            continue
        rw = real_windows(files, det_cfg, r.static_tolerance_m, r.static_clear_m,
                          r.min_static_share, cfg.window_dtype, r.topics,
                          r.decimate if what == "training" else ())
        for f, c in rw.counts.items():
            log.info("real %s windows of %s: %s", what, f, c)
        out.append(WindowSet(rw.windows, rw.labels, rw.offsets, rw.n_scans))
    return out[0], out[1]


def per_class_head(state: dict[str, torch.Tensor], n_classes: int) -> dict[str, torch.Tensor]:
    """A shared-offset network's weights for the same network with per-class offsets: every
    class's (dx, dy) output starts as the shared pair (`network.offsets: per_class` fine-tuned
    from a shared-offset model), so the widened network predicts exactly what it did."""
    out = dict(state)
    for key in ("head.weight", "head.bias"):
        w = state.get(key)
        if w is None:
            raise ValueError(f"no {key} among the weights (a wrapped or compiled module's "
                             f"state?)")
        if w.shape[0] != 1 + n_classes + 2:
            raise ValueError(f"{key} has {w.shape[0]} outputs, not the {1 + n_classes + 2} of "
                             f"a shared-offset network of {n_classes} classes")
        logits, pair = w[: 1 + n_classes], w[1 + n_classes:]
        out[key] = torch.cat([logits, pair.repeat((n_classes,) + (1,) * (w.dim() - 1))])
    return out


def _load_init_weights(model: torch.nn.Module, path: str, det_cfg: DetectorConfig,
                       what: str = "init_weights") -> None:
    """Load a checkpoint's weights into `model` (fine-tuning, a teacher); refuses another class
    set or network. A shared-offset checkpoint loads into a per-class-offset network
    (`per_class_head`)."""
    state, stored = load_checkpoint(path, det_cfg.classes)
    widen = (stored.network.offsets == "shared" and det_cfg.network.offsets == "per_class")
    network = (stored.network.model_copy(update={"offsets": det_cfg.network.offsets}) if widen
               else stored.network)
    if network != det_cfg.network or stored.cutout != det_cfg.cutout or (
            stored.temporal.scans != det_cfg.temporal.scans):
        raise ValueError(f"{path}: {what} were trained with another cutout, network or "
                         f"temporal input than detector_config asks for")
    if widen:
        try:
            state = per_class_head(state, len(det_cfg.classes))
        except ValueError as exc:
            raise ValueError(f"{path}: {what}: {exc}") from None
    try:
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(f"{path}: {what} do not fit the network: {exc}") from None


def _teacher(cfg: TrainConfig, det_cfg: DetectorConfig) -> torch.nn.Module | None:
    """The frozen network of `cfg.distill.teacher` in eval mode (None: no distillation)."""
    if cfg.distill.teacher is None:
        return None
    teacher = build_network(det_cfg)
    _load_init_weights(teacher, cfg.distill.teacher, det_cfg, "distill.teacher")
    teacher.eval()
    for p in teacher.parameters():
        p.requires_grad_(False)
    return teacher


def train(cfg: TrainConfig, out_dir: str | Path, resume: bool = False, progress: bool = True,
          detector_config: DetectorConfig | None = None) -> list[dict]:
    """Train a DROW network as `cfg` says; checkpoints go to `out_dir`. Returns the history."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    det_cfg = detector_config or load_detector_config(cfg.detector_config)
    cut = det_cfg.cutout
    if cfg.real.fragment_share > 0 and not (cut.centre and cut.clamp and not cut.raw):
        raise ValueError(f"real.fragment_share {cfg.real.fragment_share} needs centred, clamped "
                         f"windows (+1 is no return), but {cfg.detector_config}'s cutout has "
                         f"centre {cut.centre}, clamp {cut.clamp}, raw {cut.raw}")
    n_classes = len(det_cfg.classes)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    train_set = build_windows(cfg.train_data, det_cfg, progress, cfg.window_dtype)
    val_set = build_windows(cfg.val_data, det_cfg, progress, cfg.window_dtype)
    log.info("train windows %s from %d scans; val %d windows from %d scans",
             train_set.class_counts(det_cfg.classes), train_set.n_scans, len(val_set),
             val_set.n_scans)
    val_idx = np.sort(np.random.default_rng(cfg.seed + 1).permutation(len(val_set))
                      [: cfg.val_max_windows])
    real_set, real_val = _real_sets(cfg, det_cfg, progress)
    model = build_network(det_cfg)
    if cfg.init_weights is not None:
        _load_init_weights(model, cfg.init_weights, det_cfg)
    teacher = _teacher(cfg, det_cfg)
    optimiser = make_optimiser(model, cfg)
    history: list[dict] = []
    start_epoch = 0
    state_path = out_dir / STATE_FILE
    total_steps = cfg.epochs * cfg.batches_per_epoch  # the span of the learning-rate schedule
    if resume:
        if not state_path.is_file():
            raise FileNotFoundError(f"{state_path}: nothing to resume from")
        state = torch.load(state_path, map_location="cpu", weights_only=True)
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        history, start_epoch = state["history"], state["epoch"]
        made = state.get("total_steps")  # absent in states written before the schedule existed
        if cfg.optimiser.schedule == "cosine" and made is not None and made != total_steps:
            raise ValueError(f"{state_path}: the cosine schedule of this run spans {made} batches, "
                             f"the config now asks for {total_steps} (epochs x batches_per_epoch); the "
                             f"learning rate would jump back up - resume with the same epochs")
    sampler = BatchSampler(train_set, cfg, rng, real_set)
    best = min((_selection_loss(h) for h in history), default=math.inf)
    for epoch in range(start_epoch, cfg.epochs):
        if real_set is not None and cfg.real.hard_negative_share > 0 and (
                (epoch - start_epoch) % cfg.real.hard_negative_every == 0):
            p_obj = object_probability(model, real_set.windows[sampler.real_bg], n_classes)
            sampler.set_hard_weights(p_obj)
            log.info("hard negatives mined: %d real background windows, %d with p(object) > 0.5",
                     len(p_obj), int((p_obj > 0.5).sum()))
        model.train()
        t0 = time.perf_counter()
        sums = np.zeros(4)
        bar = tqdm(range(cfg.batches_per_epoch), desc=f"epoch {epoch + 1}/{cfg.epochs}",
                   unit="batch", disable=not progress, leave=False)
        for b in bar:
            lr = learning_rate(cfg.optimiser, epoch * cfg.batches_per_epoch + b, total_steps)
            for group in optimiser.param_groups:
                group["lr"] = lr
            win, lab, off = sampler.sample()
            out = model(win)
            loss, nll, rmse = drow_loss(out, lab, off, n_classes, cfg.offset_weight)
            kd = torch.zeros(())
            if teacher is not None:
                n_sim = sampler.n_from_train_data
                with torch.no_grad():
                    t_out = teacher(win[:n_sim])
                kd = distillation_loss(out[:n_sim], t_out, n_classes, cfg.distill.temperature)
                loss = loss + cfg.distill.weight * kd
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            terms = [float(t.detach()) for t in (loss, nll, rmse, kd)]
            sums += terms
            bar.set_postfix(loss=f"{terms[0]:.3f}")
        train_terms = dict(zip(("loss", "nll", "rmse", "distill"),
                               (sums / cfg.batches_per_epoch).tolist()))
        val = evaluate_windows(model, val_set, n_classes, cfg.offset_weight, val_idx)
        entry = {"epoch": epoch + 1, "lr": lr, "train": train_terms, "val": val,
                 "seconds": time.perf_counter() - t0}
        if real_val is not None:
            entry["val_real"] = evaluate_windows(model, real_val, n_classes, cfg.offset_weight,
                                                 np.arange(len(real_val)))
        history.append(entry)
        save_checkpoint(out_dir / "last.pt", model, det_cfg)
        if _selection_loss(entry) < best:
            best = _selection_loss(entry)
            save_checkpoint(out_dir / "best.pt", model, det_cfg)
        torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(),
                    "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(),
                    "history": history, "epoch": epoch + 1, "total_steps": total_steps}, state_path)
        (out_dir / "history.json").write_text(json.dumps(history, indent=1))
        msg = (f"epoch {epoch + 1}: train loss {train_terms['loss']:.4f} | val loss "
               f"{val['loss']:.4f} nll {val['nll']:.4f} rmse {val['rmse']:.3f} acc "
               f"{val['accuracy']:.3f} object recall {val['object_recall']:.3f} "
               + (f"| real val loss {entry['val_real']['loss']:.4f} object recall "
                  f"{entry['val_real']['object_recall']:.3f} " if "val_real" in entry else "")
               + f"({entry['seconds']:.0f} s)")
        if progress:
            tqdm.write(msg)
        log.info(msg)
    return history
