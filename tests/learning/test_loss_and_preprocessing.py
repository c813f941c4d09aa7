"""Loss weighting against hand-computed sums; preprocessing against closed forms; augmentation seeding."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from letac.errors import InputError
from letac.learning.loss import LossConfig, letac_loss
from letac.learning.preprocessing import (
    AugmentConfig,
    Normalise,
    PreprocessConfig,
    augment_batch,
    resize_image,
)


def test_paper_loss_matches_hand_sum() -> None:
    pred = torch.tensor([[1.0, 2.0, 4.0], [0.0, 0.0, 1.0]])
    target = torch.tensor([2.0, 1.0])
    # sample 0: errors -1, 0, 2 -> mean sq 5/3, terminal 4; sample 1: -1, -1, 0 -> 2/3, 0
    expected = ((5 / 3 + 3 * 4) + (2 / 3 + 0)) / 2
    assert float(letac_loss(pred, target, LossConfig())) == pytest.approx(expected)
    expected_authors = ((5 / 3 + 9 * 4) + (2 / 3)) / 2
    got = float(letac_loss(pred, target, LossConfig(weighting="authors_code")))
    assert got == pytest.approx(expected_authors)


def test_authors_weighting_puts_136_times_the_weight_on_the_last_step() -> None:
    n = 15
    target = torch.zeros(1)
    last = torch.zeros(1, n)
    last[0, -1] = 1.0
    other = torch.zeros(1, n)
    other[0, 3] = 1.0
    cfg = LossConfig(weighting="authors_code")
    ratio = float(letac_loss(last, target, cfg) / letac_loss(other, target, cfg))
    assert ratio == pytest.approx(136.0)
    ratio_paper = float(letac_loss(last, target, LossConfig()) / letac_loss(other, target, LossConfig()))
    assert ratio_paper == pytest.approx(46.0)


def test_loss_rejects_bad_shapes() -> None:
    with pytest.raises(InputError):
        letac_loss(torch.zeros(3), torch.zeros(3), LossConfig())


def test_normalise_is_x_over_255_over_std() -> None:
    norm = Normalise(PreprocessConfig())
    x = torch.tensor([0.0, 51.0, 255.0]).view(1, 3, 1, 1).repeat(1, 1, 2, 2)
    out = norm(x)
    np.testing.assert_allclose(out[0, :, 0, 0].numpy(), np.array([0.0, 1.0, 5.0]), rtol=1e-6)
    norm2 = Normalise(PreprocessConfig(mean=(0.5, 0.5, 0.5), std=(0.25, 0.25, 0.25)))
    np.testing.assert_allclose(
        norm2(x)[0, :, 0, 0].numpy(), (np.array([0.0, 0.2, 1.0]) - 0.5) / 0.25, rtol=1e-5
    )


def test_resize_and_center_crop(rng: np.random.Generator) -> None:
    image = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    out = resize_image(image, PreprocessConfig(height_px=60, width_px=80))
    assert out.shape == (60, 80, 3) and out.dtype == np.uint8
    # A constant image stays constant through area resizing.
    flat = np.full((240, 320, 3), 77, dtype=np.uint8)
    assert np.all(resize_image(flat, PreprocessConfig(crop="center_square")) == 77)
    # The centre crop of a frame with a marked centre square keeps exactly that square.
    marked = np.zeros((240, 320, 3), dtype=np.uint8)
    marked[:, 40:280] = 255
    assert np.all(
        resize_image(marked, PreprocessConfig(height_px=24, width_px=24, crop="center_square")) == 255
    )
    with pytest.raises(InputError):
        resize_image(image.astype(np.float32), PreprocessConfig())  # type: ignore[arg-type]


def test_augmentation_is_seeded_and_off_by_default() -> None:
    x = torch.rand(4, 3, 16, 16, generator=torch.Generator().manual_seed(1)) * 255
    assert augment_batch(x, AugmentConfig(), torch.Generator().manual_seed(0)) is x
    cfg = AugmentConfig(enabled=True, blur_prob=1.0)
    a = augment_batch(x, cfg, torch.Generator().manual_seed(3))
    b = augment_batch(x, cfg, torch.Generator().manual_seed(3))
    c = augment_batch(x, cfg, torch.Generator().manual_seed(4))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    assert a.shape == x.shape and float(a.min()) >= 0.0 and float(a.max()) <= 255.0


def test_blur_preserves_a_constant_image_and_shift_moves_content() -> None:
    x = torch.full((2, 3, 12, 12), 100.0)
    cfg = AugmentConfig(
        enabled=True,
        brightness=0.0,
        contrast=0.0,
        saturation=0.0,
        channel_gain=0.0,
        blur_prob=1.0,
        blur_sigma_max_px=1.0,
        noise_std=0.0,
        shift_max_px=0,
    )
    out = augment_batch(x, cfg, torch.Generator().manual_seed(0))
    torch.testing.assert_close(out, x)
    spot = torch.zeros(1, 3, 12, 12)
    spot[0, :, 6, 6] = 200.0
    shift_cfg = AugmentConfig(
        enabled=True,
        brightness=0.0,
        contrast=0.0,
        saturation=0.0,
        channel_gain=0.0,
        blur_prob=0.0,
        noise_std=0.0,
        shift_max_px=2,
    )
    moved = augment_batch(spot, shift_cfg, torch.Generator().manual_seed(5))
    assert float(moved.sum()) == pytest.approx(float(spot.sum()))  # the spot stays whole (|shift| <= 2)
    y, x_ = divmod(int(moved[0, 0].argmax()), 12)
    assert abs(y - 6) <= 2 and abs(x_ - 6) <= 2


def _only(**changes: object) -> AugmentConfig:
    """An enabled augmentation with every perturbation off but ``changes``."""
    off: dict[str, object] = {
        "enabled": True,
        "brightness": 0.0,
        "contrast": 0.0,
        "saturation": 0.0,
        "channel_gain": 0.0,
        "blur_prob": 0.0,
        "noise_std": 0.0,
        "shift_max_px": 0,
    }
    return AugmentConfig(**(off | changes))  # type: ignore[arg-type]


def test_lowpass_swap_exchanges_smooth_content_and_keeps_fine_detail() -> None:
    """Two images, each a smooth tint plus fine dots: a full swap (beta = 1) gives each the other's
    tint with its own dots; the fine detail is untouched (a Gaussian of 3 px barely sees it)."""
    h = w = 48
    yy, xx = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    dots = ((yy % 6 == 0) & (xx % 6 == 0)).float() * 60.0
    tint_a = torch.full((3, h, w), 80.0)
    tint_b = torch.full((3, h, w), 160.0)
    x = torch.stack([tint_a + dots, tint_b + dots])
    cfg = _only(lowpass_swap=1.0, lowpass_sigma_px=3.0)
    swapped = 0
    for seed in range(6):
        moved = augment_batch(x, cfg, torch.Generator().manual_seed(seed)) - x
        # a sample moves towards the other's tint by a share in [0, 1] of the difference (80 DN)
        assert 0.0 <= float(moved[0].mean()) <= 80.0 + 1e-3
        assert -80.0 - 1e-3 <= float(moved[1].mean()) <= 0.0
        # and smoothly: its spread is tiny against the dots' (the fine detail stays)
        assert float(moved.std(dim=(1, 2, 3)).max()) < 0.05 * float(dots.std())
        swapped += float(moved[0].mean()) > 5.0
    assert swapped >= 2
    with pytest.raises(Exception, match="lowpass_swap"):
        AugmentConfig(lowpass_swap=1.5)


def test_hue_rotation_turns_colours_about_the_grey_axis() -> None:
    """A rotation about (1, 1, 1): each pixel keeps its grey level (channel sum) and its distance
    from black, grey pixels stay grey, and a half turn maps a colour's chroma to its opposite."""
    x = 100.0 + 50.0 * torch.rand(3, 3, 8, 8, generator=torch.Generator().manual_seed(2))
    x[0] = 120.0  # a grey sample
    cfg = _only(hue_rotation_deg=180.0)
    y = augment_batch(x, cfg, torch.Generator().manual_seed(0))
    torch.testing.assert_close(y.sum(dim=1), x.sum(dim=1), atol=1e-3, rtol=0)
    torch.testing.assert_close(y.norm(dim=1), x.norm(dim=1), atol=1e-3, rtol=0)
    torch.testing.assert_close(y[0], x[0], atol=1e-3, rtol=0)
    assert float((y[1:] - x[1:]).abs().max()) > 1.0
    with pytest.raises(Exception, match="hue_rotation_deg"):
        AugmentConfig(hue_rotation_deg=270.0)
