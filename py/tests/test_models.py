"""Architectures: output shapes, the zero-order-hold skip, the streaming LSTM."""

import pytest

torch = pytest.importorskip("torch")

from tactile.models import ARCHITECTURES, LstmStep, build_model, skip_matrix  # noqa: E402

IN = ["operator.p_x", "operator.v_x", "operator.f_z"]
OUT = ["operator.p_x", "operator.p_y", "operator.v_x", "operator.f_z"]


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_each_architecture_predicts_a_gaussian_per_channel_and_step(arch):
    torch.manual_seed(0)
    net = build_model(arch, 10, 7, IN, OUT).eval()
    mean, log_var = net(torch.randn(5, 10, len(IN)))
    assert mean.shape == (5, 7, len(OUT)) and log_var.shape == (5, 7, len(OUT))
    assert torch.isfinite(mean).all() and torch.isfinite(log_var).all()


def test_paper_sizes_fc_twelve_by_hundred_resnet_thirty_two_lstm_two_by_128():
    fc = build_model("fc", 10, 10, IN, OUT)
    widths = [m.out_features for m in fc.body if isinstance(m, torch.nn.Linear)]
    assert widths == [100] * 12
    res = build_model("resnet", 10, 10, IN, OUT)
    assert sum(isinstance(m, torch.nn.Linear) for m in res.modules()) == 32
    lstm = build_model("lstm", 10, 10, IN, OUT)
    assert (lstm.lstm.num_layers, lstm.lstm.hidden_size) == (2, 128)


def test_skip_matrix_selects_outputs_that_are_inputs():
    s = skip_matrix(IN, OUT)
    assert s.tolist() == [[1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]


def test_zero_head_predicts_the_zero_order_hold():
    net = build_model("fc", 10, 3, IN, OUT).eval()
    with torch.no_grad():
        net.head.linear.weight.zero_()
        net.head.linear.bias.zero_()
    x = torch.randn(4, 10, len(IN))
    mean, _ = net(x)
    torch.testing.assert_close(mean[:, :, 0], x[:, -1:, 0].expand(4, 3))
    torch.testing.assert_close(mean[:, :, 1], torch.zeros(4, 3))


def test_streaming_lstm_after_w_steps_equals_the_window_model():
    torch.manual_seed(1)
    net = build_model("lstm", 10, 5, IN, OUT).eval()
    step = LstmStep(net).eval()
    x = torch.randn(3, 10, len(IN))
    with torch.no_grad():
        want_mean, want_lv = net(x)
        h = torch.zeros(2, 3, 128)
        c = torch.zeros(2, 3, 128)
        for t in range(10):
            mean, lv, h, c = step(x[:, t : t + 1], h, c)
    torch.testing.assert_close(mean, want_mean, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(lv, want_lv, rtol=1e-5, atol=1e-6)


def test_unknown_architecture_is_an_error_naming_it():
    with pytest.raises(ValueError, match="'cnn'"):
        build_model("cnn", 10, 10, IN, OUT)


def test_training_defaults_are_the_papers_and_the_plus_methods_use_adam():
    """paper.md: SGD with momentum 0.9, lr 0.01, batch 32, dropout, MC-JSD from epoch 1."""
    from tactile.train import TrainConfig, make_optimiser, method_config

    cfg = TrainConfig()
    assert cfg.batch_size == 32 and cfg.optimizer == "sgd"
    net = torch.nn.Linear(3, 2)
    opt = make_optimiser(net, cfg)
    assert isinstance(opt, torch.optim.SGD)
    assert opt.defaults["lr"] == 0.01 and opt.defaults["momentum"] == 0.9
    assert cfg.kl_warmup_epochs == 0 and cfg.dropout > 0 and not (cfg.hold_skip or cfg.last_sample_inputs)
    assert not cfg.noise_floor and cfg.lefo_game == "alternating"
    assert method_config("gp-sfv") == TrainConfig(method="gp-sfv")
    plus = method_config("gp-sfv+")
    assert plus.hold_skip and plus.last_sample_inputs and plus.noise_floor and plus.kl_warmup_epochs == 2
    assert plus.lefo_game == "weighted" and plus.dropout == 0.0
    assert isinstance(make_optimiser(net, plus), torch.optim.Adam)
    # One switch alone: the ablation of the paper's method.
    assert method_config("gp-sfv", optimizer="adam", hold_skip=None) == TrainConfig(method="gp-sfv",
                                                                                     optimizer="adam")
    with pytest.raises(ValueError, match="unknown method 'gp-foo'"):
        method_config("gp-foo")
    with pytest.raises(ValueError, match="unknown optimizer 'rmsprop'"):
        make_optimiser(net, TrainConfig(optimizer="rmsprop"))
