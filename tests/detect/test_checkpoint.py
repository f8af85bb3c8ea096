import numpy as np
import pytest
import torch

from tests.detect.helpers import random_net
from drow_detect import detector as detector_mod
from drow_detect.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from drow_detect.config import DetectorConfig, VotingConfig
from drow_detect.detector import Detector


def test_round_trip(tmp_path):
    net = random_net(2, seed=3)
    cfg = DetectorConfig(classes=("wheelchair", "walker"),
                         voting=VotingConfig(threshold=0.3, class_weights={
                             "background": 0.38, "wheelchair": 0.6, "walker": 0.49}))
    path = save_checkpoint(tmp_path / "m.pt", net, cfg)
    raw = torch.load(path, weights_only=True)
    assert set(raw) == {"format_version", "classes", "config", "state_dict"}
    assert raw["classes"] == ["wheelchair", "walker"] and isinstance(raw["config"], dict)
    state, cfg2 = load_checkpoint(path)
    assert cfg2 == cfg
    det = Detector.load(path, classes=("wheelchair", "walker"))
    assert det.config == cfg
    x = np.random.default_rng(0).uniform(-1, 1, (40, 48)).astype(np.float32)
    with torch.inference_mode():
        ref = net(torch.from_numpy(x)[:, None])
    np.testing.assert_allclose(det.model(torch.from_numpy(x)[:, None]).detach().numpy(),
                               ref.numpy(), atol=1e-6)
    # voting may be overridden at load time
    det = Detector.load(path, voting=VotingConfig(threshold=0.7, class_weights=cfg.voting.class_weights))
    assert det.config.voting.threshold == 0.7
    with pytest.raises(ValueError, match="class_weights"):   # must cover the checkpoint's classes
        Detector.load(path, voting=VotingConfig(class_weights={"background": 1.0, "walker": 1.0}))


def test_refuses_other_class_set(tmp_path):
    path = save_checkpoint(tmp_path / "m.pt", random_net(2),
                           DetectorConfig(classes=("wheelchair", "walker"),
                                          voting=VotingConfig(class_weights={
                                              "background": 1.0, "wheelchair": 1.0, "walker": 1.0})))
    with pytest.raises(CheckpointError) as e:
        Detector.load(path, classes=("wheelchair", "walker", "person"))
    msg = str(e.value)
    assert str(path) in msg and "['wheelchair', 'walker']" in msg
    assert "['wheelchair', 'walker', 'person']" in msg


def test_refuses_wrong_version_and_junk(tmp_path):
    path = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    data = torch.load(path, weights_only=True)
    data["format_version"] = 99
    torch.save(data, tmp_path / "v99.pt")
    with pytest.raises(CheckpointError, match="format_version 99"):
        load_checkpoint(tmp_path / "v99.pt")
    (tmp_path / "junk.pt").write_text("not a checkpoint")
    with pytest.raises(CheckpointError, match="junk.pt"):
        load_checkpoint(tmp_path / "junk.pt")
    with pytest.raises(FileNotFoundError):
        load_checkpoint(tmp_path / "missing.pt")


def test_refuses_corrupt_weights_and_config_naming_the_file_and_entry(tmp_path):
    path = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())

    def broken(name, change):
        data = torch.load(path, weights_only=True)
        change(data)
        torch.save(data, tmp_path / name)
        return tmp_path / name

    nan = broken("nan.pt", lambda d: d["state_dict"]["features.0.weight"].view(-1).__setitem__(
        3, float("nan")))
    with pytest.raises(CheckpointError, match=r"nan.pt: state_dict entry 'features.0.weight' "
                                              r"holds 1 non-finite"):
        Detector.load(nan)
    shape = broken("shape.pt", lambda d: d["state_dict"].__setitem__(
        "features.0.weight", torch.zeros(3, 3)))
    with pytest.raises(CheckpointError, match=r"shape.pt: its weights do not fit .*size "
                                              r"mismatch for features.0.weight"):
        Detector.load(shape)
    extra = broken("extra.pt", lambda d: d["state_dict"].__setitem__("head.bogus", torch.ones(1)))
    with pytest.raises(CheckpointError, match=r"extra.pt: .*Unexpected key\(s\).*head.bogus"):
        Detector.load(extra)
    cfg = broken("cfg.pt", lambda d: d["config"]["voting"]["class_weights"].__setitem__(
        "person", float("nan")))
    with pytest.raises(CheckpointError, match=r"cfg.pt \[config\]: key "
                                              r"'voting.class_weights.person'.*finite"):
        Detector.load(cfg)


def test_default_weights_missing_is_clear(tmp_path, monkeypatch):
    monkeypatch.setattr(detector_mod, "DEFAULT_WEIGHTS", tmp_path / "weights" / "default.pt")
    with pytest.raises(FileNotFoundError, match=r"shipped DROW model .*default\.pt is missing.*pass a checkpoint"):
        Detector.load()


def test_cuda_only_when_available():
    if torch.cuda.is_available():
        pytest.skip("CUDA present: the refusal cannot be checked here")
    with pytest.raises(RuntimeError, match="CUDA is not available"):
        Detector(random_net(3), DetectorConfig(), device="cuda")


def _flip_a_byte_inside_the_largest_record(path):
    """Flip one byte in the middle of the archive's largest record (a weight tensor's bytes)."""
    import struct
    import zipfile
    with zipfile.ZipFile(path) as archive:
        info = max(archive.infolist(), key=lambda i: i.file_size)
    data = bytearray(path.read_bytes())
    name_len, extra_len = struct.unpack("<HH", data[info.header_offset + 26:info.header_offset + 30])
    start = info.header_offset + 30 + name_len + extra_len
    data[start + info.file_size // 2] ^= 0x40
    path.write_bytes(bytes(data))
    return info.filename


def test_a_flipped_byte_in_the_weights_is_refused_naming_the_record(tmp_path):
    path = save_checkpoint(tmp_path / "m.pt", random_net(3, seed=1), DetectorConfig())
    good = torch.load(path, weights_only=True)["state_dict"]
    record = _flip_a_byte_inside_the_largest_record(path)
    bad = torch.load(path, weights_only=True)["state_dict"]  # torch alone loads it ...
    assert [k for k in good if not torch.equal(good[k], bad[k])]  # ... with a wrong weight
    with pytest.raises(CheckpointError, match=rf"m.pt: corrupt: record '{record}' does not "
                                              r"match its stored CRC-32"):
        load_checkpoint(path)


def test_checksums_are_written_whatever_torchs_option_and_absent_ones_are_not_checked(tmp_path):
    import zipfile
    before = torch.serialization.get_crc32_options()
    torch.serialization.set_crc32_options(False)
    try:
        path = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
        assert torch.serialization.get_crc32_options() is False  # the caller's option kept
        data = torch.load(path, weights_only=True)
        torch.save(data, tmp_path / "no_crc.pt")  # a checkpoint saved elsewhere without them
    finally:
        torch.serialization.set_crc32_options(before)
    with zipfile.ZipFile(path) as archive:
        assert all(i.CRC for i in archive.infolist()) and archive.testzip() is None
    with zipfile.ZipFile(tmp_path / "no_crc.pt") as archive:
        assert not any(i.CRC for i in archive.infolist())
    state, _ = load_checkpoint(tmp_path / "no_crc.pt")
    assert all(torch.equal(state[k], data["state_dict"][k]) for k in state)


@pytest.mark.parametrize("name", ["default.pt", "sim_only.pt", "temporal.pt"])
def test_the_shipped_weights_pass_their_checksums(name):
    from pathlib import Path
    import zipfile
    path = Path(detector_mod.__file__).parent / "weights" / name
    with zipfile.ZipFile(path) as archive:
        assert all(i.CRC for i in archive.infolist()) and archive.testzip() is None
    load_checkpoint(path)
