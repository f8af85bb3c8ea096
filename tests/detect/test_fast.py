import numpy as np
import pytest
import torch

from tests.detect.helpers import random_net
from drow_detect.config import DetectorConfig, InferenceConfig, NetworkConfig
from drow_detect.detector import Detector
from drow_detect.fast import (BF16_TOLERANCE, FoldedDrowNet, FusedDrowNet, fast_network,
                             network_precision)
from drow_detect.scan import Scan


@pytest.mark.parametrize("n_classes,offset_sets", [(2, 1), (3, 1), (3, 3)])
def test_fast_paths_equal_eager(n_classes, offset_sets):
    net = random_net(n_classes, seed=n_classes, offset_sets=offset_sets)
    x = torch.randn(300, 1, 48).clamp(-1, 1)
    with torch.inference_mode():
        ref = net(x)
        assert ref.abs().max() > 0.1                 # a non-trivial output
        folded = FoldedDrowNet(net).eval()(x)
        np.testing.assert_allclose(folded.numpy(), ref.numpy(), atol=1e-4)
        impls = {"default": fast_network(net), "fused": FusedDrowNet(net),
                 "traced": fast_network(net, prefer="traced"),
                 "folded": fast_network(net, prefer="folded")}
        assert isinstance(impls["default"], FusedDrowNet)
        assert isinstance(impls["traced"], torch.jit.ScriptModule)
        for name, impl in impls.items():
            for b in (1, 5, 300):       # any batch size, not only the planned/traced one
                np.testing.assert_allclose(impl(x[:b]).numpy(), ref[:b].numpy(), atol=1e-4,
                                           err_msg=name)


@pytest.mark.parametrize("offsets", ["shared", "per_class"])
def test_fast_detector_equals_reference_detector(offsets):
    net = random_net(3, seed=5, offset_sets=1 if offsets == "shared" else 3)
    rng = np.random.default_rng(0)
    r = 3.0 + rng.normal(0, 0.3, 450)
    r[100:120] = np.nan
    scan = Scan.drow(r)
    cfg = DetectorConfig(voting=DetectorConfig().voting.model_copy(update={"threshold": 0.0}),
                         network=NetworkConfig(offsets=offsets))
    fast = Detector(net, cfg)
    slow = Detector(net, cfg.model_copy(update={"inference": InferenceConfig(fast=False)}))
    assert not isinstance(slow.net, torch.jit.ScriptModule)
    w = fast.windows([scan])[1][0]
    pf, of = fast.run_network(w)
    ps, os_ = slow.run_network(w)
    np.testing.assert_allclose(pf, ps, atol=1e-5)
    np.testing.assert_allclose(of, os_, atol=1e-5)
    df, ds = fast.detect(scan), slow.detect(scan)
    assert len(df) == len(ds) > 0
    for a, b in zip(df, ds):
        # sub-cell peaks (voting.refine_peaks) carry the networks' 1e-5 differences into the
        # position: a micrometre; at the cell centres they were equal
        assert a.cls == b.cls and abs(a.x - b.x) < 1e-6 and abs(a.y - b.y) < 1e-6
        assert abs(a.score - b.score) < 1e-4


def test_chunked_network_calls_equal_one_call():
    net = random_net(3, seed=7)
    w = np.random.default_rng(1).uniform(-1, 1, (1000, 48)).astype(np.float32)
    one = Detector(net, DetectorConfig())
    chunked = Detector(net, DetectorConfig(inference=InferenceConfig(max_batch_windows=97)))
    for a, b in zip(one.run_network(w), chunked.run_network(w)):
        np.testing.assert_allclose(a, b, atol=1e-6)


def test_a_detector_refuses_a_net_whose_offsets_differ_from_its_config():
    with pytest.raises(ValueError, match="offset pair"):
        Detector(random_net(3, offset_sets=3), DetectorConfig())
    with pytest.raises(ValueError, match="per_class"):
        Detector(random_net(3), DetectorConfig(network=NetworkConfig(offsets="per_class")))


bf16_kernels = pytest.mark.skipif(not torch.ops.mkldnn._is_mkldnn_bf16_supported(),
                                  reason="this CPU/torch build has no bfloat16 oneDNN kernels")


@bf16_kernels
@pytest.mark.parametrize("in_channels", [1, 5])
def test_bf16_network_is_close_to_float32_and_not_equal(in_channels):
    net = random_net(3, seed=11, in_channels=in_channels)
    x = torch.randn(200, in_channels, 48).clamp(-1, 1)
    with torch.inference_mode():
        ref = FoldedDrowNet(net).eval()(x)
        bf16 = FusedDrowNet(net, dtype=torch.bfloat16)
        got = bf16(x)
    assert network_precision(bf16) == "bfloat16"
    err = float((got - ref).abs().max()) / max(1.0, float(ref.abs().max()))
    assert 0 < err < BF16_TOLERANCE      # really bfloat16 (not float32), within the tolerance
    assert got.dtype == torch.float32    # outputs stay float32 for the softmax and voting


def test_auto_precision_follows_the_cpu(monkeypatch):
    import drow_detect.fast as fast
    monkeypatch.setattr(fast, "bf16_is_native", lambda: False)
    assert fast.resolve_precision("auto") == "float32"
    net = random_net(3, seed=2)
    assert network_precision(fast_network(net, precision="auto")) == "float32"
    monkeypatch.setattr(fast, "bf16_is_native", lambda: True)
    assert fast.resolve_precision("auto") == "bfloat16"
    assert fast.resolve_precision("float32") == "float32"


def test_an_unknown_precision_is_refused_naming_the_key():
    with pytest.raises(ValueError, match="precision"):
        InferenceConfig(precision="float16")
