import math

import numpy as np
import pytest
import torch

from drow_detect.checkpoint import load_checkpoint
from drow_detect.config import DetectorConfig, NetworkConfig
from drow_detect.data.sources import annotated_scans
from drow_detect.detector import Detector
from drow_detect.scan import DROW_N_BEAMS
from drow_detect.train_config import TrainConfig, load_train_config
from drow_detect.train_cli import main as train_main
from drow_detect.training import build_windows, drow_loss, train
from drow_detect.yaml_config import repo_config_dir
from tests.synthetic import synthetic_split as _synthetic_split


def test_train_config_defaults_equal_shipped_yaml():
    assert load_train_config(repo_config_dir() / "train.yaml") == TrainConfig()


def test_windows_and_targets_from_annotated_scans(tmp_path):
    split = _synthetic_split(tmp_path / "train", 4, seed=1)
    ws = build_windows([split], DetectorConfig())
    assert ws.n_scans == 4 and ws.windows.shape == (4 * DROW_N_BEAMS, 48)
    counts = ws.class_counts(DetectorConfig().classes)
    assert counts["wheelchair"] > 20 and counts["walker"] == counts["person"] == 0
    fg = ws.labels > 0
    # object windows point at the object: |offset| stays within the label radius plus the disc
    assert np.all(np.hypot(ws.offsets[fg, 0], ws.offsets[fg, 1]) < 0.6 + 1e-6)
    assert np.all(ws.offsets[~fg] == 0)


def test_loss_is_nll_plus_rmse_over_object_windows():
    out = torch.zeros(4, 1 + 3 + 2)
    out[:, 4:] = torch.tensor([[0.0, 0.0], [3.0, 4.0], [1.0, 1.0], [9.0, 9.0]])
    labels = torch.tensor([1, 2, 0, 0])
    offsets = torch.zeros(4, 2)
    total, nll, rmse = drow_loss(out, labels, offsets, 3)
    assert nll.item() == pytest.approx(math.log(4))  # zero logits: uniform over 4 outputs
    # only the two object windows count: sqrt(mean(0, 0, 9, 16)) = sqrt(25 / 4)
    assert rmse.item() == pytest.approx(2.5)
    assert total.item() == pytest.approx(math.log(4) + 2.5)


def test_per_class_offsets_count_only_the_labelled_class_pair():
    out = torch.zeros(4, 1 + 3 + 2 * 3)
    pairs = torch.full((4, 3, 2), 7.0)                  # the other classes' pairs: never counted
    pairs[0, 0] = torch.tensor([0.0, 0.0])              # window 0 is a wheelchair (class 0)
    pairs[1, 1] = torch.tensor([3.0, 4.0])              # window 1 is a walker (class 1)
    out[:, 4:] = pairs.reshape(4, 6)
    labels = torch.tensor([1, 2, 0, 0])
    total, nll, rmse = drow_loss(out, labels, torch.zeros(4, 2), 3)
    assert rmse.item() == pytest.approx(2.5)            # as the shared case above
    assert nll.item() == pytest.approx(math.log(4))


def _tiny_cfg(tmp_path, **kw):
    base = dict(train_data=(str(tmp_path / "train"),), val_data=(str(tmp_path / "val"),),
                epochs=3, batches_per_epoch=8, batch_size=128, seed=3, val_max_windows=2000)
    base.update(kw)
    return TrainConfig(**base)


@pytest.fixture()
def tiny_data(tmp_path):
    _synthetic_split(tmp_path / "train", 12, seed=2)
    _synthetic_split(tmp_path / "val", 4, seed=3)
    return tmp_path


def test_tiny_training_lowers_the_loss_and_saves_checkpoints(tiny_data):
    torch.set_num_threads(1)
    cfg = _tiny_cfg(tiny_data, epochs=4)
    history = train(cfg, tiny_data / "run", progress=False)
    assert len(history) == 4
    assert history[-1]["val"]["loss"] < history[0]["val"]["loss"]
    assert history[-1]["val"]["loss"] < math.log(4) + 0.3  # better than the zero-init output
    state, det_cfg = load_checkpoint(tiny_data / "run" / "best.pt",
                                     classes=["wheelchair", "walker", "person"])
    assert det_cfg == DetectorConfig() and "head.weight" in state
    assert (tiny_data / "run" / "history.json").is_file()


def test_training_per_class_offsets_lowers_the_loss_and_loads_into_a_detector(tiny_data):
    torch.set_num_threads(1)
    det_cfg = DetectorConfig(network=NetworkConfig(offsets="per_class"))
    history = train(_tiny_cfg(tiny_data, epochs=3), tiny_data / "run", progress=False,
                    detector_config=det_cfg)
    assert history[-1]["val"]["loss"] < history[0]["val"]["loss"]
    det = Detector.load(tiny_data / "run" / "best.pt")
    assert det.config == det_cfg and det.model.offset_sets == 3
    scan, _ = next(iter(annotated_scans(sorted((tiny_data / "val").glob("*.csv"))[0])))
    probs, offsets = det.run_network(det.windows([scan])[1][0])
    assert offsets.shape == (probs.shape[0], 3, 2)


def test_resume_continues_exactly(tiny_data):
    torch.set_num_threads(1)
    full = train(_tiny_cfg(tiny_data), tiny_data / "full", progress=False)
    train(_tiny_cfg(tiny_data, epochs=2), tiny_data / "split", progress=False)
    resumed = train(_tiny_cfg(tiny_data), tiny_data / "split", resume=True, progress=False)
    assert [h["epoch"] for h in resumed] == [1, 2, 3]
    assert resumed[-1]["val"]["loss"] == pytest.approx(full[-1]["val"]["loss"], rel=1e-5)
    a, _ = load_checkpoint(tiny_data / "full" / "last.pt")
    b, _ = load_checkpoint(tiny_data / "split" / "last.pt")
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)


def test_cli_reports_config_errors(tmp_path, capsys):
    bad = tmp_path / "train.yaml"
    bad.write_text("epochs: many\n")
    assert train_main(["--config", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "key 'epochs'" in err


def test_cosine_schedule_hand_values_and_history():
    from drow_detect.train_config import OptimiserConfig
    from drow_detect.training import learning_rate

    const = OptimiserConfig(lr=0.5)
    assert [learning_rate(const, s, 11) for s in (0, 5, 10)] == [0.5, 0.5, 0.5]
    cos = OptimiserConfig(name="adam", lr=1e-3, schedule="cosine", final_lr_factor=0.1)
    assert learning_rate(cos, 0, 11) == pytest.approx(1e-3)
    assert learning_rate(cos, 5, 11) == pytest.approx(1e-3 * (0.1 + 0.9 * 0.5))  # half way
    assert learning_rate(cos, 10, 11) == pytest.approx(1e-4)  # the last batch
    # a quarter of the way: 0.5 (1 + cos(pi / 4)) of the span above the floor
    assert learning_rate(cos, 25, 101) == pytest.approx(1e-3 * (0.1 + 0.9 * 0.5 * (1 + 0.5 ** 0.5)))
    lrs = [learning_rate(cos, s, 101) for s in range(101)]
    assert all(a >= b for a, b in zip(lrs, lrs[1:]))


def test_cosine_training_sets_the_optimiser_rate(tiny_data):
    torch.set_num_threads(1)
    from drow_detect.train_config import OptimiserConfig

    opt = OptimiserConfig(name="adam", lr=2e-3, schedule="cosine", final_lr_factor=0.05)
    history = train(_tiny_cfg(tiny_data, epochs=2, optimiser=opt), tiny_data / "cos", progress=False)
    # the rate of each epoch's last batch: step 7 and 15 of 16
    assert history[0]["lr"] == pytest.approx(2e-3 * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * 7 / 15))))
    assert history[1]["lr"] == pytest.approx(1e-4)
    assert history[-1]["val"]["loss"] < math.log(4)
    # the optimiser itself ran at that rate (not only the history says so)
    state = torch.load(tiny_data / "cos" / "train_state.pt", weights_only=True)
    assert state["optimiser"]["param_groups"][0]["lr"] == pytest.approx(1e-4)
    assert state["total_steps"] == 16


def test_shipped_model_recipe_differs_from_the_defaults_only_where_it_says():
    recipe = load_train_config(repo_config_dir() / "train_default_model.yaml")
    base = TrainConfig()
    assert recipe.optimiser.name == "adam" and recipe.optimiser.schedule == "cosine"
    assert (recipe.epochs, recipe.batches_per_epoch) == (80, 400)
    same = {k for k in TrainConfig.model_fields if getattr(recipe, k) == getattr(base, k)}
    assert set(TrainConfig.model_fields) - same == {"epochs", "batches_per_epoch", "optimiser"}


def test_cosine_resume_with_other_epochs_is_refused(tiny_data):
    torch.set_num_threads(1)
    from drow_detect.train_config import OptimiserConfig

    opt = OptimiserConfig(name="adam", lr=2e-3, schedule="cosine")
    train(_tiny_cfg(tiny_data, epochs=1, optimiser=opt), tiny_data / "c", progress=False)
    with pytest.raises(ValueError, match="spans 8 batches"):
        train(_tiny_cfg(tiny_data, epochs=2, optimiser=opt), tiny_data / "c", resume=True,
              progress=False)
    done = train(_tiny_cfg(tiny_data, epochs=1, optimiser=opt), tiny_data / "c", resume=True,
                 progress=False)
    assert [h["epoch"] for h in done] == [1]  # same schedule: nothing left to do


def test_float16_windows_round_within_their_precision_and_train(tiny_data):
    torch.set_num_threads(1)
    full = build_windows([tiny_data / "train"], DetectorConfig())
    half = build_windows([tiny_data / "train"], DetectorConfig(), dtype="float16")
    assert half.windows.dtype == np.float16 and full.windows.dtype == np.float32
    np.testing.assert_allclose(half.windows.astype(np.float32), full.windows, atol=2 ** -11)
    from drow_detect.training import BatchSampler
    win, _, _ = BatchSampler(half, _tiny_cfg(tiny_data), np.random.default_rng(0)).sample()
    assert win.dtype == torch.float32
    history = train(_tiny_cfg(tiny_data, window_dtype="float16", epochs=2), tiny_data / "h",
                    progress=False)
    assert history[-1]["val"]["loss"] < math.log(4)


def test_distillation_loss_is_the_scaled_kl_of_the_tempered_softmaxes():
    from drow_detect.training import distillation_loss
    student = torch.tensor([[0.0, 1.0, -1.0, 2.0, 0.3, 0.4], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    teacher = torch.tensor([[1.0, 0.0, 0.5, 0.0, 9.0, 9.0], [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    t = 2.0

    def softmax(z):
        e = np.exp(z / t)
        return e / e.sum()
    p_s = [softmax(np.array(r[:4], float)) for r in student.tolist()]
    p_t = [softmax(np.array(r[:4], float)) for r in teacher.tolist()]
    # by hand: the mean over windows of sum p_t log(p_t / p_s), times T^2; offsets never count
    want = t * t * np.mean([np.sum(a * np.log(a / b)) for a, b in zip(p_t, p_s)])
    got = distillation_loss(student, teacher, 3, t)
    assert got.item() == pytest.approx(want, rel=1e-5)
    assert distillation_loss(teacher, teacher, 3, t).item() == pytest.approx(0.0, abs=1e-7)


def _mean_kl(a, b, windows):
    from drow_detect.training import distillation_loss
    a.eval(), b.eval()
    with torch.no_grad():
        x = torch.from_numpy(windows.astype(np.float32))
        return distillation_loss(b(x), a(x), 3, 1.0).item()


def test_distillation_keeps_the_student_near_its_teacher(tiny_data):
    from drow_detect.network import build_network
    from drow_detect.train_config import DistillConfig, OptimiserConfig
    torch.set_num_threads(1)
    opt = OptimiserConfig(name="adam", lr=3e-3)
    train(_tiny_cfg(tiny_data, epochs=1, optimiser=opt), tiny_data / "teacher", progress=False)
    teacher_path = str(tiny_data / "teacher" / "last.pt")
    runs = {}
    for name, distill in (("free", DistillConfig()),
                          ("kept", DistillConfig(teacher=teacher_path, weight=20.0))):
        cfg = _tiny_cfg(tiny_data, epochs=2, optimiser=opt, init_weights=teacher_path,
                        distill=distill, seed=5)
        runs[name] = train(cfg, tiny_data / name, progress=False)
    assert all(h["train"]["distill"] == 0.0 for h in runs["free"])
    assert all(h["train"]["distill"] > 0.0 for h in runs["kept"])
    val = build_windows([tiny_data / "val"], DetectorConfig()).windows
    nets = {}
    for name in ("teacher", "free", "kept"):
        state, det_cfg = load_checkpoint(tiny_data / name / "last.pt")
        nets[name] = build_network(det_cfg)
        nets[name].load_state_dict(state)
    drift_free = _mean_kl(nets["teacher"], nets["free"], val)
    drift_kept = _mean_kl(nets["teacher"], nets["kept"], val)
    assert drift_kept < 0.5 * drift_free


def test_a_teacher_of_another_network_is_refused(tiny_data):
    from drow_detect.train_config import DistillConfig
    torch.set_num_threads(1)
    per_class = DetectorConfig(network=NetworkConfig(offsets="per_class"))
    train(_tiny_cfg(tiny_data, epochs=1), tiny_data / "pc", progress=False,
          detector_config=per_class)
    cfg = _tiny_cfg(tiny_data, epochs=1,
                    distill=DistillConfig(teacher=str(tiny_data / "pc" / "best.pt")))
    with pytest.raises(ValueError, match="distill.teacher"):
        train(cfg, tiny_data / "x", progress=False)


@pytest.mark.parametrize("architecture", ["cnn", "mlp"])
def test_a_shared_offset_model_widens_to_per_class_offsets(tmp_path, architecture):
    """Fine-tuning a shared-offset checkpoint into `offsets: per_class` starts every class's
    offset pair at the shared one: the widened network predicts exactly what it did (the
    paper's CNN and the ablation's MLP, whose heads are a Conv1d and a Linear)."""
    from drow_detect.checkpoint import save_checkpoint
    from drow_detect.network import build_network
    from drow_detect.training import _load_init_weights, per_class_head
    torch.manual_seed(0)
    shared_cfg = DetectorConfig(network=NetworkConfig(architecture=architecture))
    shared = build_network(shared_cfg)
    with torch.no_grad():
        for p in shared.parameters():
            p.normal_(0.0, 0.1)
    shared.eval()
    path = save_checkpoint(tmp_path / "shared.pt", shared, shared_cfg)
    per_class_cfg = DetectorConfig(network=NetworkConfig(architecture=architecture,
                                                         offsets="per_class"))
    wide = build_network(per_class_cfg)
    _load_init_weights(wide, str(path), per_class_cfg)
    wide.eval()
    x = torch.randn(16, 48)
    with torch.no_grad():
        a, b = shared(x), wide(x)
    n = len(shared_cfg.classes)
    assert b.shape == (16, 1 + n + 2 * n)
    torch.testing.assert_close(b[:, : 1 + n], a[:, : 1 + n])
    for c in range(n):
        torch.testing.assert_close(b[:, 1 + n + 2 * c: 1 + n + 2 * c + 2], a[:, 1 + n:])
    with pytest.raises(ValueError, match="head.weight"):
        per_class_head(wide.state_dict(), n)  # already per class: not a shared head
    # the other way round stays refused: per-class offsets cannot be averaged back silently
    back = build_network(shared_cfg)
    save_checkpoint(tmp_path / "wide.pt", wide, per_class_cfg)
    with pytest.raises(ValueError, match="another cutout, network"):
        _load_init_weights(back, str(tmp_path / "wide.pt"), shared_cfg)
