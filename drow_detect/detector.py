"""The DROW detector: Scan -> cutouts -> CNN -> votes -> grid blur + maxima -> Detections.

`Detector` wraps a trained `DrowNet` with its `DetectorConfig`; `Detector.load` builds one from a
checkpoint (default: the weights shipped inside the package). Detections are in the scan's own
(laser) frame. Temporal models (`temporal.scans` > 1) take each scan with its re-projected past
scans (`drow_detect.temporal`).
"""

from __future__ import annotations

import copy
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import torch
from threadpoolctl import ThreadpoolController

from drow_detect.checkpoint import CheckpointError, load_checkpoint
from drow_detect.calibration import calibrated
from drow_detect.config import CalibrationConfig, DetectorConfig, InferenceConfig, VotingConfig
from drow_detect.cutout import cutout_windows, temporal_windows
from drow_detect.detection import Detection  # re-exported: the detector's output type
from drow_detect.fast import Precision, fast_network, network_precision
from drow_detect.network import DrowNet, build_network
from drow_detect.scan import Scan
from drow_detect.targets import offsets_to_xy
from drow_detect.temporal import ScanHistory, check_pose
from drow_detect.voting import GridDetections, vote, vote_weight
from drow_detect.yaml_config import config_from_mapping

DEFAULT_WEIGHTS = Path(__file__).resolve().parent / "weights" / "default.pt"
"""Where the shipped default model lives (inside the package, loads on the CPU)."""
T = TypeVar("T")
WINDOW_BUCKET = 32
"""Network calls are padded to a multiple of this many windows: the number of valid beams
varies from scan to scan, and each new batch shape costs oneDNN a kernel compilation (20-80 ms,
the 95th percentile of per-scan time before); padding keeps a laser to a handful of shapes."""
TEMPORAL_WEIGHTS = DEFAULT_WEIGHTS.with_name("temporal.pt")
"""The shipped temporal model (five scans per input; needs odometry): ``Detector.load(TEMPORAL_WEIGHTS)``."""


def _device(device: str | torch.device) -> torch.device:
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise RuntimeError(f"device '{device}' asked for, but CUDA is not available here")
    return dev


class Detector:
    """DROW detection with a trained network (CPU unless a CUDA device is asked for).

    A single-scan model (the paper's) detects each scan on its own (`detect`, `detect_batch`); a
    temporal one (`temporal`) also needs the scan's past, re-projected with odometry: use
    `detect_sequence` along a laser stream, or pass the `inputs` of a `history()`.
    """

    def __init__(self, model: torch.nn.Module, config: DetectorConfig | None = None,
                 device: str | torch.device = "cpu") -> None:
        self.config = config if config is not None else DetectorConfig()
        self.classes: tuple[str, ...] = self.config.classes
        if getattr(model, "n_classes", None) != len(self.classes):
            raise ValueError(f"model has {getattr(model, 'n_classes', '?')} classes, config has "
                             f"{len(self.classes)}: {list(self.classes)}")
        if getattr(model, "n_samples", None) != self.config.cutout.n_samples:
            raise ValueError(f"model takes windows of {getattr(model, 'n_samples', '?')} samples, "
                             f"config cutout.n_samples is {self.config.cutout.n_samples}")
        if getattr(model, "in_channels", 1) != self.config.temporal.scans:
            raise ValueError(f"model takes {getattr(model, 'in_channels', 1)} input channel(s), "
                             f"config temporal.scans is {self.config.temporal.scans}")
        if getattr(model, "offset_sets", 1) != self.config.offset_sets:
            raise ValueError(f"model predicts {getattr(model, 'offset_sets', 1)} offset pair(s) per "
                             f"window, config network.offsets '{self.config.network.offsets}' "
                             f"needs {self.config.offset_sets}")
        self.device = _device(device)
        if self.config.inference.num_threads > 0:
            torch.set_num_threads(self.config.inference.num_threads)
        self.model = model.eval().to(self.device)
        fast = self.config.inference.fast and self.device.type == "cpu"
        if fast and isinstance(self.model, DrowNet):  # the MLP ablation runs eager
            self.net: torch.nn.Module = fast_network(
                self.model, precision=self.config.inference.precision)
        else:
            self.net = self.model
        self.precision = network_precision(self.net)
        """The arithmetic the network runs in here: "float32" or "bfloat16"."""
        self._warm: set[int] = set()  # padded batch sizes `warm_up` has run

    # -- construction -------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path | None = None, classes: Sequence[str] | None = None,
             device: str | torch.device = "cpu", voting: VotingConfig | None = None,
             precision: Precision | None = None) -> "Detector":
        """A detector from a checkpoint (None: the shipped default), optionally with another
        voting section or inference precision (`InferenceConfig.precision`; None: the
        checkpoint's); refuses a checkpoint for another class set than `classes`."""
        if path is None:
            path = DEFAULT_WEIGHTS
            if not path.is_file():
                raise FileNotFoundError(
                    f"the shipped DROW model {path} is missing (the package was installed "
                    f"without its weights?); pass a checkpoint path")
        state, config = load_checkpoint(path, classes)
        if voting is not None:  # re-validated: the voting section must cover the classes
            data = config.model_dump(mode="json")
            data["voting"] = voting.model_dump(mode="json")
            config = config_from_mapping(DetectorConfig, data, f"{path} [config, voting override]")
        if precision is not None:
            config = config.model_copy(update={"inference": config.inference.model_copy(
                update={"precision": InferenceConfig(precision=precision).precision})})
        model = build_network(config)
        try:
            model.load_state_dict(state)
        except RuntimeError as exc:  # torch lists the missing, unexpected and misshapen keys
            raise CheckpointError(f"{path}: its weights do not fit the network its config "
                                  f"describes: {' '.join(str(exc).split())}") from None
        return cls(model, config, device)

    def with_laser_mount(self, mount: tuple[float, float, float]) -> "Detector":
        """This detector for a robot whose laser sits at `mount` (x, y, yaw) on the base: the
        pose that turns base odometry into laser poses for temporal inputs (the data readers'
        streams, and `detect_sequence(..., base_poses=True)`); same network."""
        temporal = self.config.temporal.model_copy(
            update={"laser_mount": check_pose(mount, "laser mount")})
        other = copy.copy(self)  # shares the network
        other.config = self.config.model_copy(update={"temporal": temporal})
        return other

    # -- the stages (public so that benchmarks and training can time and reuse them) -----

    @property
    def temporal(self) -> bool:
        """Whether the model takes past scans too (`temporal.scans` > 1): it then needs each
        scan's input ranges (`inputs`, from `drow_detect.temporal.ScanHistory`)."""
        return self.config.temporal.scans > 1

    def _refusal(self, scan: Scan, inputs: np.ndarray | None) -> ValueError | None:
        """Why `_check_inputs` refuses one scan (and its temporal inputs), or None."""
        try:
            self._check_inputs([scan], [inputs] if self.temporal else None)
        except ValueError as exc:
            return exc
        return None

    def _check_inputs(self, scans: Sequence[Scan], inputs: Sequence[np.ndarray] | None) -> None:
        cap = self.config.inference.max_beams
        for s in scans:
            if s.n_beams > cap:
                raise ValueError(f"scan at stamp {s.stamp:.6f} (frame '{s.frame_id}'): "
                                 f"{s.n_beams} beams, more than inference.max_beams = {cap} "
                                 f"(a laser fault or a wrong message; raise the cap in the "
                                 f"detector config if the laser really has that many)")
        t = self.config.temporal.scans
        if inputs is None:
            if t > 1:
                raise ValueError(f"this model is temporal ({t} scans per input): pass each scan's "
                                 f"input ranges (ScanHistory.step), or use detect_sequence")
            return
        if len(inputs) != len(scans):
            raise ValueError(f"{len(inputs)} inputs for {len(scans)} scans")
        pad = self.config.cutout.padding_depth
        for s, ch in zip(scans, inputs):
            if np.shape(ch) != (t, s.n_beams):
                raise ValueError(f"scan at stamp {s.stamp:.6f}: inputs must be ({t}, "
                                 f"{s.n_beams}) ranges, got {np.shape(ch)}")
            if not np.array_equal(ch[0], s.filled(pad)):
                raise ValueError(f"scan at stamp {s.stamp:.6f}: the first input channel is not "
                                 f"this scan (filled with padding {pad:g} m)")

    def windows(self, scans: Sequence[Scan], inputs: Sequence[np.ndarray] | None = None
                ) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Per scan its filled ranges (N,) and windows (N, n) (temporal: (N, T, n) from
        `inputs`), batched over equal beam counts."""
        self._check_inputs(scans, inputs)
        cfg = self.config.cutout
        filled = [s.filled(cfg.padding_depth) for s in scans]
        wins: list[np.ndarray | None] = [None] * len(scans)
        by_count: dict[int, list[int]] = {}
        for i, s in enumerate(scans):
            by_count.setdefault(s.n_beams, []).append(i)
        for idx in by_count.values():
            ranges = np.stack([filled[i] for i in idx])
            inc = np.array([scans[i].angle_increment for i in idx])
            if self.temporal:
                batch = temporal_windows(np.stack([inputs[i] for i in idx]), inc, cfg)  # type: ignore[index]
            else:
                batch = cutout_windows(ranges, inc, cfg)
            for j, i in enumerate(idx):
                wins[i] = batch[j]
        return filled, wins  # type: ignore[return-value]

    def warm_up(self, n_windows: int, budget_s: float = 2.0) -> int:
        """Run the network once on every padded batch shape up to `n_windows` windows (one
        laser's beam count) that this detector has not run yet, the largest (the commonest: most
        beams valid) first, until `budget_s` seconds are spent (the largest in any case);
        returns how many it ran.

        Each new shape costs oneDNN a kernel compilation (20-80 ms) and keeps that kernel in
        memory, so without this a live node's first scans with fewer or more valid beams than
        before are late, and its memory climbs for minutes as rarer shapes appear (the detector
        alone on a 450-beam simulated log, the heap trimmed every 13 scans: 311 -> 346 MiB over
        1,200 scans; warmed first, flat within 0.5 MiB after the first scan). Here 0.1 s for
        450 or 768 beams, 0.2 s for 1,081, 0.9 s for 2,000. Without `voting.skip_no_return`
        every call has all of a scan's windows: one shape."""
        cfg = self.config
        shape = (cfg.cutout.n_samples,) if not self.temporal else (cfg.temporal.scans,
                                                                    cfg.cutout.n_samples)
        top = min(max(int(n_windows), 0), cfg.inference.max_batch_windows)
        sizes = range(WINDOW_BUCKET, top + WINDOW_BUCKET, WINDOW_BUCKET)
        if not cfg.voting.skip_no_return:
            sizes = sizes[-1:]
        t0, done = time.perf_counter(), 0
        for m in reversed(sizes):
            if m in self._warm:
                continue
            if done and time.perf_counter() - t0 > budget_s:  # the largest always
                break
            self.run_network(np.ones((m, *shape), dtype=np.float32))
            self._warm.add(m)
            done += 1
        return done

    def run_network(self, windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Class probabilities (M, 1 + C) and offsets (M, 2) (per-class offsets: (M, C, 2)) of
        windows (M, n) or (M, T, n)."""
        n_cls = 1 + len(self.classes)
        m = windows.shape[0]
        off_shape = (2,) if self.config.offset_sets == 1 else (self.config.offset_sets, 2)
        if m == 0:
            return np.zeros((0, n_cls)), np.zeros((0, *off_shape))
        step = self.config.inference.max_batch_windows
        outs = []
        with torch.inference_mode():
            x_all = torch.from_numpy(np.ascontiguousarray(windows, dtype=np.float32))
            for start in range(0, m, step):
                x = x_all[start:start + step]
                x = (x.unsqueeze(1) if x.dim() == 2 else x).to(self.device)
                n = x.shape[0]
                pad = -n % WINDOW_BUCKET  # a few batch shapes only: oneDNN compiles a kernel
                if pad:                   # per new shape (tens of ms each)
                    x = torch.cat([x, x.new_zeros((pad, *x.shape[1:]))])
                outs.append(self.net(x)[:n].reshape(n, -1).float().cpu())
            out = torch.cat(outs) if len(outs) > 1 else outs[0]
            probs = torch.softmax(out[:, :n_cls], dim=1)
        offsets = out[:, n_cls:].numpy().astype(np.float64).reshape(m, *off_shape)
        return probs.numpy().astype(np.float64), offsets

    def to_detections(self, det: GridDetections) -> list[Detection]:
        """`Detection` objects, named classes, from the voting arrays of one scan, by
        decreasing score; with `calibration` coefficients the score is the calibrated
        probability of a real object of the detection's class (`drow_detect.calibration`)."""
        cal = self.config.calibration
        score = det.score
        if cal.coefficients and len(score):
            p = np.asarray(det.probs, dtype=np.float64)
            total = p.sum(axis=1)
            own = p[np.arange(len(p)), det.label] / np.where(total > 0, total, 1.0)
            score = calibrated(det.score, own, det.label, self.classes, cal)
        out = []
        for (x, y), s, p, k in zip(det.xy, score, det.probs, det.label):
            out.append(Detection(float(x), float(y), float(s), self.classes[int(k)],
                                 {c: float(v) for c, v in zip(self.classes, p)}))
        if cal.coefficients:
            out.sort(key=lambda d: -d.score)
        return out

    def published(self, detections: Sequence[Detection]) -> list[Detection]:
        """The detections at or above their class's operating threshold
        (`calibration.thresholds`): what `drow-detect` and the ROS outputs publish by default.
        The tracker takes every detection instead."""
        th = self.config.calibration.thresholds
        return [d for d in detections if d.score >= th.get(d.cls, 0.0)]

    def with_calibration(self, calibration: CalibrationConfig) -> "Detector":
        """This detector (same network) with another calibration section."""
        other = copy.copy(self)
        other.config = config_from_mapping(
            DetectorConfig, {**self.config.model_dump(mode="json"),
                             "calibration": calibration.model_dump(mode="json")},
            "calibration override")
        return other

    # -- detection ------------------------------------------------------------------------

    def detect(self, scan: Scan) -> list[Detection]:
        """Detections of one scan, by decreasing score."""
        return self.detect_batch([scan])[0]

    def votes(self, scans: Sequence[Scan], inputs: Sequence[np.ndarray] | None = None
              ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per scan its windows' votes: predicted centres (M, 2), or (M, C, 2) with per-class
        offsets, and softmax (M, 1 + C).

        One network call for all the scans' windows; windows on no-return beams are skipped when
        `voting.skip_no_return`. This is everything before voting (tuning re-votes these).
        A temporal model needs each scan's `inputs` (T, N).
        """
        if not scans:
            return []
        filled, wins = self.windows(scans, inputs)
        keep = [s.valid if self.config.voting.skip_no_return else np.ones(s.n_beams, bool)
                for s in scans]
        probs, offsets = self.run_network(np.concatenate([w[k] for w, k in zip(wins, keep)]))
        out = []
        start = 0
        for scan, r, k in zip(scans, filled, keep):
            stop = start + int(k.sum())
            out.append((offsets_to_xy(r[k], scan.angles[k], offsets[start:stop]),
                        probs[start:stop]))
            start = stop
        return out

    def detect_batch(self, scans: Sequence[Scan], inputs: Sequence[np.ndarray] | None = None
                     ) -> list[list[Detection]]:
        """Detections of each scan; one network call for all their windows (a temporal model
        needs their `inputs`, see `votes`)."""
        cfg = self.config.voting
        votes = self.votes(scans, inputs)
        with single_threaded_blas():
            return [self.to_detections(vote(xy, p, self.classes, cfg,
                                            vote_weight(s.angle_increment, cfg)))
                    for s, (xy, p) in zip(scans, votes)]

    def history(self) -> ScanHistory:
        """An empty history of this model's temporal input, for one laser stream."""
        return ScanHistory(self.config.temporal)

    def stream(self, items: Iterable[tuple[Scan, np.ndarray | None, T]], batch_scans: int = 16,
               votes: bool = False) -> Iterator[tuple[Scan, T, Any]]:
        """(scan, payload, its detections) for every (scan, inputs, payload) of `items`, in
        order, `batch_scans` scans per network call: the one loop every batch user shares.

        `inputs`: a temporal model's (T, N) ranges (`ScanHistory.step`), None for a single-scan
        model. With `votes` the result is the scan's (xy, probs) of `votes` instead (tuning
        re-votes those). On an error of `items`, or a scan the detector refuses (too many
        beams, wrong inputs), the scans before it are yielded first.
        """
        def run(chunk: list) -> list:
            scans = [s for s, _, _ in chunk]
            inputs = [x for _, x, _ in chunk] if self.temporal else None
            return self.votes(scans, inputs) if votes else self.detect_batch(scans, inputs)

        for chunk in batched(items, batch_scans):
            try:
                results = run(chunk)
            except ValueError:  # a refused scan: the ones before it still come out
                why = [self._refusal(scan, x) for scan, x, _ in chunk]
                bad = next((i for i, w in enumerate(why) if w is not None), None)
                if bad is None:
                    raise
                for (scan, _, payload), result in zip(chunk, run(chunk[:bad]) if bad else []):
                    yield scan, payload, result
                raise why[bad] from None
            for (scan, _, payload), result in zip(chunk, results):
                yield scan, payload, result

    def detect_sequence(self, items: Iterable[tuple[Scan, Sequence[float] | None]],
                        batch_scans: int = 16, history: ScanHistory | None = None,
                        base_poses: bool = False) -> Iterator[list[Detection]]:
        """Detections of every scan of one laser stream, in order, from (scan, pose).

        The pose is the laser's (x, y, phi) in a fixed (odometry) frame at the scan's stamp, or
        with `base_poses` the robot base's (odometry), which `temporal.laser_mount` turns into
        the laser's. A single-scan model ignores poses (they may be None). Scans are run
        `batch_scans` at a time.
        """
        history = history if history is not None else self.history()
        pad = self.config.cutout.padding_depth

        def with_inputs() -> Iterator[tuple[Scan, np.ndarray | None, None]]:
            for scan, pose in items:
                if not self.temporal:
                    yield scan, None, None
                    continue
                if pose is None:
                    raise ValueError(f"scan at stamp {scan.stamp:.6f}: a temporal model needs "
                                     f"the pose of every scan")
                yield scan, history.step(scan, pose, pad, base=base_poses), None  # type: ignore[arg-type]

        for _, _, dets in self.stream(with_inputs(), batch_scans):
            yield dets


_BLAS: ThreadpoolController | None = None


def single_threaded_blas() -> Any:
    """A context in which NumPy's and SciPy's BLAS run on one thread.

    Voting's matrix products are small; OpenBLAS threads for them, then spins its idle threads,
    which steal the cores from torch's next network call: on 2 cores that doubled the median
    time per scan and made the 95th percentile 90 ms (measured with benchmarks/pipeline.py)."""
    global _BLAS
    if _BLAS is None:
        _BLAS = ThreadpoolController()
    return _BLAS.limit(limits=1, user_api="blas")


def batched(items: Iterable[T], size: int) -> Iterator[list[T]]:
    """Consecutive lists of `size` items (the last may be shorter). Should reading `items`
    fail, the items read before the error are yielded first, then the error is raised: the
    output of everything readable is kept."""
    if size < 1:
        raise ValueError(f"batch size must be at least 1, got {size}")
    batch: list[T] = []
    try:
        for item in items:
            batch.append(item)
            if len(batch) == size:
                yield batch
                batch = []
    except Exception:
        if batch:
            yield batch
        raise
    if batch:
        yield batch
