import pytest
import torch

from drow_detect.config import DetectorConfig, NetworkConfig
from drow_detect.network import (DrowMLP, DrowNet, FastDropout, output_length, own_class_offsets,
                                 split_outputs)


def test_parameter_count_paper_model():
    n = sum(p.numel() for p in DrowNet(2).parameters())
    assert 270_000 <= n <= 290_000  # the paper's ~0.28 M (1.1 MB)


@pytest.mark.parametrize("classes", [("wheelchair", "walker"), ("wheelchair", "walker", "person"),
                                     ("person",)])
def test_output_width_follows_classes_and_starts_at_zero(classes):
    cfg = DetectorConfig(classes=classes)
    net = DrowNet.from_config(cfg).eval()
    out = net(torch.randn(7, 1, 48))
    assert out.shape == (7, cfg.n_outputs) == (7, 1 + len(classes) + 2)
    assert torch.count_nonzero(out) == 0
    logits, off = split_outputs(out, len(classes))
    assert logits.shape == (7, 1 + len(classes)) and off.shape == (7, 2)


def test_per_class_offsets_widen_the_head_and_split_class_major():
    cfg = DetectorConfig(network=NetworkConfig(offsets="per_class"))
    assert cfg.n_outputs == 1 + 3 + 6 and cfg.offset_sets == 3
    for net in (DrowNet.from_config(cfg), DrowMLP(3, offset_sets=3)):
        assert net.eval()(torch.randn(5, 1, 48)).shape == (5, 10)
    out = torch.arange(2 * 10, dtype=torch.float32).reshape(2, 10)
    logits, off = split_outputs(out, 3)
    assert logits.shape == (2, 4) and off.shape == (2, 3, 2)
    assert off[1, 2].tolist() == [18.0, 19.0]                 # class 2's pair: the last two
    own = own_class_offsets(off, torch.tensor([3, 0]))
    assert own.tolist() == [[8.0, 9.0], [14.0, 15.0]]         # window 0: class 2; 1: background
    with pytest.raises(ValueError, match="offset sets"):
        DrowNet(3, offset_sets=2)


def test_valid_convolution_lengths():
    net = DrowNet(2).eval()
    lengths = []
    for m in list(net.features) + [net.head]:
        if isinstance(m, (torch.nn.Conv1d, torch.nn.MaxPool1d)):
            m.register_forward_hook(lambda mod, i, o: lengths.append(o.shape[-1]))
    net(torch.randn(2, 1, 48))
    assert lengths == [44, 40, 20, 16, 14, 7, 3, 1]
    kernels = [m.kernel_size[0] for m in net.modules() if isinstance(m, torch.nn.Conv1d)]
    channels = [m.out_channels for m in net.modules() if isinstance(m, torch.nn.Conv1d)]
    assert kernels == [5, 5, 5, 3, 5, 3] and channels == [64, 64, 128, 128, 256, 5]
    drops = [m.p for m in net.modules() if isinstance(m, FastDropout)]
    assert drops == [0.25] * 5  # after each hidden convolution
    assert output_length(48) == 1


def test_other_window_length_refused():
    with pytest.raises(ValueError, match="48"):
        DrowNet(2, n_samples=32)


def test_training_mode_uses_dropout_and_batch_norm():
    torch.manual_seed(0)
    net = DrowNet(2)
    torch.nn.init.normal_(net.head.weight)
    x = torch.randn(16, 1, 48)
    net.train()
    a, b = net(x), net(x)
    assert not torch.allclose(a, b)  # dropout active
    net.eval()
    assert torch.equal(net(x), net(x))


def test_mlp_ablation_has_the_same_outputs_and_zero_head():
    import torch

    from drow_detect.config import DetectorConfig
    from drow_detect.network import DrowMLP, build_network

    cfg = DetectorConfig.model_validate({"network": {"architecture": "mlp"}})
    net = build_network(cfg)
    assert isinstance(net, DrowMLP) and net.n_classes == 3 and net.n_samples == 48
    out = net.eval()(torch.randn(7, 1, 48))
    assert out.shape == (7, 1 + 3 + 2) and torch.count_nonzero(out) == 0
    n_params = sum(p.numel() for p in net.parameters())
    assert n_params == 48 * 256 + 2 * 256 + 256 * 256 + 2 * 256 + 256 * 6 + 6


def test_fast_dropout_matches_nn_dropout_in_distribution_and_gradient():
    torch.manual_seed(0)
    x = torch.rand(200, 64, 50) + 0.5  # no zeros, so a zero in the output is a dropped value
    drop = FastDropout(0.25).train()
    xg = x.clone().requires_grad_(True)
    y = drop(xg)
    dropped = y == 0
    n = dropped.numel()
    share = dropped.float().mean().item()
    assert abs(share - 0.25) < 4 * (0.25 * 0.75 / n) ** 0.5  # Bernoulli(0.25), 4 sigma
    ref = torch.nn.functional.dropout(x, 0.25, training=True)
    assert abs((ref == 0).float().mean().item() - share) < 8 * (0.25 * 0.75 / n) ** 0.5
    assert torch.allclose(y[~dropped], x[~dropped] / 0.75)  # kept values scaled like nn.Dropout
    y.sum().backward()
    assert torch.equal(xg.grad, (~dropped).float() / 0.75)  # the gradient is the same mask
    drop.eval()
    assert torch.equal(drop(x), x)
    with pytest.raises(ValueError, match="dropout probability"):
        FastDropout(1.0)
