import json

import pytest

from drow_detect.config import DetectorConfig
from evaluation.ablations import VARIANTS, main, variant_config
from tests.synthetic import synthetic_split


def test_variants_change_exactly_one_thing():
    base = DetectorConfig()
    assert variant_config(base, VARIANTS["paper"]) == base
    assert variant_config(base, VARIANTS["no centring"]).cutout.centre is False
    assert variant_config(base, VARIANTS["raw window"]).cutout == base.cutout.model_copy(
        update={"raw": True})
    assert variant_config(base, VARIANTS["MLP"]).network.architecture == "mlp"
    with pytest.raises(Exception):
        variant_config(base, {"cutout": {"no_such_switch": True}})


def test_ablations_train_tune_and_evaluate_every_variant(tmp_path):
    for split, n, seed in (("train", 10, 1), ("val", 3, 2), ("test", 4, 3)):
        synthetic_split(tmp_path / split, n, seed)
    out = tmp_path / "abl"
    assert main(["--train", str(tmp_path / "train"), "--val", str(tmp_path / "val"),
                 "--test", str(tmp_path / "test"), "--out", str(out), "--epochs", "1",
                 "--batches-per-epoch", "3", "--tune-trials", "2",
                 "--variants", "paper", "MLP", "-q"]) == 0
    summary = json.loads((out / "ablations.json").read_text())
    assert [v["name"] for v in summary["variants"]] == ["paper", "MLP"]
    assert "1 epochs x 3 batches" in summary["budget"]
    for v in summary["variants"]:
        m = v["metrics"]["0.5"]
        assert m["wheelchair"]["n_gt"] == 8 and m["agnostic"]["n_gt"] == 8
    report = (out / "report.md").read_text()
    assert "| paper |" in report and "| MLP |" in report and "1 epochs x 3 batches" in report
    assert (out / "ablations.png").stat().st_size > 10_000
    assert (out / "MLP" / "tuned.pt").is_file()
