"""Policies: every registered network maps its observation sizes to (mu, sigma, value) and rejects others."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import torch

from avlib.models import NETWORKS, ModelsConfig, create_policy
from avlib.models.layers import ObservationSizeError
from avlib.schema import from_data

ACT = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)


def _tiny() -> ModelsConfig:
    cfg = ModelsConfig()
    cfg.vit.depth, cfg.vit.embed_dim, cfg.vit.num_heads, cfg.vit.head_hidden = 1, 32, 2, 64
    return cfg


def _obs(h: int, w: int) -> gymnasium.spaces.Box:
    return gymnasium.spaces.Box(0, 255, (h, w, 3), np.uint8)


ACCEPTED = [("cnn", 70, 310), ("cnn", 128, 128), ("cnn", 61, 61), ("vit", 144, 144), ("vit", 32, 48),
            ("resnet50", 128, 128), ("resnet50", 32, 32)]


@pytest.mark.parametrize(("name", "h", "w"), ACCEPTED)
def test_accepts_its_sizes(name: str, h: int, w: int) -> None:
    torch.manual_seed(0)
    policy = create_policy(name, _obs(h, w), ACT, _tiny()).eval()
    x = torch.randint(0, 256, (2, h, w, 3), dtype=torch.uint8)
    mu, sigma, value = policy(x)
    assert mu.shape == (2, 1) and sigma.shape == (2, 1) and value.shape == (2,)
    assert torch.isfinite(mu).all() and (sigma > 0).all() and torch.isfinite(value).all()
    assert policy.features_dim > 0


@pytest.mark.parametrize(("name", "h", "w", "needle"), [("cnn", 60, 310, "60x310"), ("cnn", 32, 32, "32x32"),
                                                        ("vit", 140, 144, "140x144"), ("resnet50", 31, 64, "31x64")])
def test_rejects_other_sizes(name: str, h: int, w: int, needle: str) -> None:
    with pytest.raises(ObservationSizeError, match=needle):
        create_policy(name, _obs(h, w), ACT, _tiny())


def test_rejects_non_images_and_unknown_names() -> None:
    with pytest.raises(ObservationSizeError, match="HWC"):
        create_policy("cnn", gymnasium.spaces.Box(0, 1, (8,), np.float32), ACT)
    with pytest.raises(ValueError, match="unknown model"):
        create_policy("mlp", _obs(64, 64), ACT)


def test_registry_and_paper_shapes() -> None:
    assert set(NETWORKS) == {"cnn", "vit", "resnet50", "cnn_authors", "vit_authors"}
    cnn = create_policy("cnn", _obs(70, 310), ACT)
    convs = [m for m in cnn.encoder.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs] == [(24, 5, 2), (36, 5, 2), (48, 5, 2),
                                                                              (64, 3, 1), (64, 3, 1)]
    assert sum(isinstance(m, torch.nn.GroupNorm) for m in cnn.encoder.modules()) == 5
    vit = create_policy("vit", _obs(144, 144), ACT)
    assert vit.actor[0].out_features == 2048 and vit.critic[0].out_features == 2048
    assert vit.encoder.pos_embed.shape[1] == (144 // 16) ** 2 + 1


def test_uint8_is_normalized_inside_and_gradients_reach_the_encoder() -> None:
    torch.manual_seed(0)
    policy = create_policy("cnn", _obs(64, 64), ACT)
    x = torch.randint(0, 256, (3, 64, 64, 3), dtype=torch.uint8)
    out_u8 = policy(x)
    out_f = policy(x.float())  # the same values as floats on the 0..255 scale
    assert torch.equal(out_u8[0], out_f[0])
    mu, sigma, value = out_u8
    (mu.sum() + sigma.sum() + value.sum()).backward()
    first = policy.encoder.net[0].weight.grad
    assert first is not None and first.abs().sum() > 0


def test_initial_sigma_follows_config() -> None:
    cfg = ModelsConfig(init_sigma=0.3)
    policy = create_policy("cnn", _obs(64, 64), ACT, cfg)
    _, sigma, _ = policy(torch.zeros(1, 64, 64, 3, dtype=torch.uint8))
    assert sigma.item() == pytest.approx(0.3, abs=0.02)


def test_resnet_norm_choice() -> None:
    group = create_policy("resnet50", _obs(32, 32), ACT)
    assert any(isinstance(m, torch.nn.GroupNorm) for m in group.encoder.modules())
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in group.encoder.modules())
    cfg = ModelsConfig()
    cfg.resnet50.norm = "batch"
    batch = create_policy("resnet50", _obs(32, 32), ACT, cfg).eval()
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in batch.encoder.modules())
    mu, _, _ = batch(torch.zeros(1, 32, 32, 3, dtype=torch.uint8))  # acting at batch size 1 works in eval mode
    assert torch.isfinite(mu).all()


@pytest.mark.parametrize("name", ["cnn", "vit", "resnet50"])
def test_bf16_precision_runs_the_encoder_in_bfloat16_and_keeps_the_heads_in_float32(name: str) -> None:
    size = {"cnn": 64, "vit": 32, "resnet50": 32}[name]
    full, half = ModelsConfig(), ModelsConfig(precision="bf16")
    for cfg in (full, half):
        cfg.vit.depth, cfg.vit.embed_dim, cfg.vit.num_heads, cfg.vit.head_hidden, cfg.vit.patch_size = 1, 32, 2, 64, 8
    torch.manual_seed(0)
    reference = create_policy(name, _obs(size, size), ACT, full)
    policy = create_policy(name, _obs(size, size), ACT, half)
    policy.load_state_dict(reference.state_dict())
    seen: list[torch.dtype] = []
    first_conv = next(m for m in policy.encoder.modules() if isinstance(m, torch.nn.Conv2d))
    first_conv.register_forward_hook(lambda _m, _i, out: seen.append(out.dtype))
    x = torch.randint(0, 256, (4, size, size, 3), dtype=torch.uint8)
    mu, sigma, value = policy(x)
    assert seen == [torch.bfloat16]
    assert mu.dtype == sigma.dtype == value.dtype == torch.float32
    for ours, exact in zip((mu, sigma, value), reference(x), strict=True):
        assert not torch.equal(ours, exact)  # really computed at lower precision ...
        torch.testing.assert_close(ours, exact, rtol=0.05, atol=0.02)  # ... and close to the float32 result
    (mu.sum() + value.sum()).backward()
    assert all(p.grad is None or p.grad.dtype == torch.float32 for p in policy.parameters())
    with pytest.raises(ValueError, match=r"models\.precision: 'fp16'.*bf16"):
        from_data(ModelsConfig, {"precision": "fp16"}, "models")
    with pytest.raises(ValueError, match="precision 'fp16'"):
        create_policy(name, _obs(size, size), ACT, ModelsConfig(precision="fp16"))  # type: ignore[arg-type]
