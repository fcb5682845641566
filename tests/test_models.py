"""Model building blocks: shapes, invariances, gradients (tiny sizes, CPU)."""

import pytest

torch = pytest.importorskip("torch")

from graspapp.models.pvcnn import PVCNNEncoder, devoxelize, voxelize  # noqa: E402
from graspapp.models.resnet1d import FiLMResNet1D  # noqa: E402


def test_voxelize_devoxelize_reproduces_a_smooth_field():
    torch.manual_seed(0)
    coords = torch.rand(1, 20000, 3)                                 # every voxel occupied
    for axis in range(3):                                            # catches swapped axes
        field = coords[..., axis:axis + 1].transpose(1, 2)
        back = devoxelize(voxelize(field, coords, 8), coords)
        assert (back - field).abs().mean() < 0.05


def test_encoder_is_permutation_invariant_and_takes_any_n():
    torch.manual_seed(0)
    enc = PVCNNEncoder(latent_dim=32, channels=(8, 16), resolutions=(8, 4), hidden=32).eval()
    pts = torch.randn(2, 300, 3) * 0.05
    with torch.no_grad():
        z = enc(pts)
        z_perm = enc(pts[:, torch.randperm(300)])
        z_other_n = enc(torch.randn(2, 517, 3) * 0.05)
    assert z.shape == (2, 32) and z_other_n.shape == (2, 32)
    assert torch.allclose(z, z_perm, atol=1e-5)


def test_film_resnet_conditions_and_backpropagates():
    torch.manual_seed(0)
    net = FiLMResNet1D(in_dim=6, out_dim=8, cond_dim=16, channels=(8, 16), length=8)
    x, c = torch.randn(4, 6), torch.randn(4, 16)
    y = net(x, c)
    assert y.shape == (4, 8)
    assert not torch.allclose(net(x, c), net(x, torch.randn(4, 16)))   # the condition matters
    y.pow(2).mean().backward()
    assert all(p.grad is not None for p in net.parameters())


def test_grasp_vector_round_trip():
    import numpy as np
    from scipy.spatial.transform import Rotation

    from graspapp.geometry.grasp_vector import decode_grasps, encode_grasps
    T = np.tile(np.eye(4), (50, 1, 1))
    T[:, :3, :3] = Rotation.random(50, random_state=0).as_matrix()
    T[:, :3, 3] = np.random.default_rng(0).normal(0, 0.05, (50, 3))
    c = np.array([0.1, -0.2, 0.3])
    v = encode_grasps(T, c)
    assert v.shape == (50, 6) and np.abs(v[:, 3:]).max() <= 2.0 + 1e-9
    assert np.allclose(decode_grasps(v, c), T)
    # encoding the grasp centre instead of the base: same round trip, translation = centre
    d = 0.1034
    vc = encode_grasps(T, c, origin=d)
    assert np.allclose(vc[:, :3] * 0.05 + c, T[:, :3, 3] + d * T[:, :3, 2]) and np.allclose(vc[:, 3:], v[:, 3:])
    assert np.allclose(decode_grasps(vc, c, origin=d), T)


@pytest.mark.parametrize("sampler", ["ddpm", "ddim", "dpmsolver++", "unipc"])
def test_samplers_are_interchangeable_on_one_network(sampler):
    pytest.importorskip("diffusers")
    from graspapp.models.graspldm import GraspLDMConfig, LatentDenoiser, diffusion_loss, sample_latents
    torch.manual_seed(0)
    cfg = GraspLDMConfig(shape_dim=8, latent_dim=4, denoiser_width=16, denoiser_blocks=1)
    den = LatentDenoiser(cfg, cond_dim=16)
    opt = torch.optim.Adam(den.parameters(), 1e-3)
    shape = torch.randn(32, 8)
    z0 = torch.randn(32, 4) * 0.1 + 1.0
    for _ in range(3):  # a few steps: plumbing, not quality
        loss = diffusion_loss(den, z0, shape)
        opt.zero_grad()
        loss.backward()
        opt.step()
    z = sample_latents(den, shape[:5], sampler, steps=20 if sampler == "ddpm" else 5,
                       generator=torch.Generator().manual_seed(1))
    assert z.shape == (5, 4) and torch.isfinite(z).all()


def test_vae_forward_and_safetensors_round_trip(tmp_path):
    from safetensors.torch import load_file, save_file

    from graspapp.models.graspldm import GraspLDMConfig, GraspVAE
    torch.manual_seed(0)
    cfg = GraspLDMConfig(shape_dim=16, latent_dim=4, vae="resnet1d", vae_channels=(8, 16), pvcnn_channels=(8, 8),
                         pvcnn_resolutions=(8, 4))
    vae = GraspVAE(cfg).eval()
    pts, g = torch.randn(2, 256, 3), torch.randn(2, 6)
    with torch.no_grad():
        shape = vae.encode_shape(pts)
        mu, logvar = vae.encode(g, shape)
        v, width = vae.decode(mu, shape)
    assert shape.shape == (2, 16) and mu.shape == logvar.shape == (2, 4)
    assert v.shape == (2, 6) and width.shape == (2,) and (width >= 0).all()
    save_file(vae.state_dict(), tmp_path / "vae.safetensors")
    other = GraspVAE(cfg).eval()
    other.load_state_dict(load_file(tmp_path / "vae.safetensors"))
    with torch.no_grad():
        assert torch.allclose(other.decode(mu, other.encode_shape(pts))[0], v)


def _tiny_denoiser(num_tasks: int = 0):
    from graspapp.models.graspldm import GraspLDMConfig, LatentDenoiser
    cfg = GraspLDMConfig(shape_dim=8, latent_dim=4, denoiser_width=16, denoiser_blocks=1)
    return LatentDenoiser(cfg, cond_dim=16, num_tasks=num_tasks).eval()


def test_hand_written_ddim_equals_diffusers_ddim():
    pytest.importorskip("diffusers")
    from graspapp.models.graspldm import ddim_sample, sample_latents
    torch.manual_seed(0)
    den = _tiny_denoiser()
    shape = torch.randn(6, 8)
    ours = ddim_sample(den, shape, steps=20, generator=torch.Generator().manual_seed(3))
    ref = sample_latents(den, shape, "ddim", steps=20, generator=torch.Generator().manual_seed(3))
    assert torch.allclose(ours, ref, atol=1e-4)


def _assert_guidance_mixes(den, z, t, shape, task, cond, uncond, w):
    from graspapp.models.graspldm import guided_eps
    assert not torch.allclose(cond, uncond)
    assert torch.allclose(guided_eps(den, z, t, shape, task, 1.0), cond)
    assert torch.allclose(guided_eps(den, z, t, shape, task, w), uncond + w * (cond - uncond), atol=1e-6)


def test_classifier_free_guidance_mixes_the_task_and_unconditional_predictions():
    torch.manual_seed(0)
    den = _tiny_denoiser(num_tasks=3)
    torch.nn.init.normal_(den.task.weight)
    z, t, shape, task = torch.randn(5, 4), torch.randint(0, 1000, (5,)), torch.randn(5, 8), torch.tensor([0, 1, 2, 0, 1])
    with torch.no_grad():
        cond, uncond = den(z, t, shape, task), den(z, t, shape, None)
        assert torch.allclose(den(z, t, shape, torch.full_like(task, -1)), uncond)   # -1: no task
        _assert_guidance_mixes(den, z, t, shape, task, cond, uncond, 3.0)


def test_shape_guidance_mixes_the_shape_and_mean_shape_predictions():
    torch.manual_seed(0)
    den = _tiny_denoiser()
    den.shape_mean.normal_()
    z, t, shape = torch.randn(5, 4), torch.randint(0, 1000, (5,)), torch.randn(5, 8)
    drop = torch.ones(5, dtype=torch.bool)
    with torch.no_grad():
        cond, uncond = den(z, t, shape), den(z, t, shape, drop_shape=drop)
        # without its shape every row sees the mean training shape
        assert torch.allclose(uncond, den(z, t, den.shape_mean.expand(5, -1)), atol=1e-6)
        assert torch.allclose(uncond, den(z, t, torch.randn(5, 8), drop_shape=drop))
        _assert_guidance_mixes(den, z, t, shape, None, cond, uncond, 2.0)


def test_guidance_applies_only_below_guidance_t_max():
    from graspapp.models.graspldm import ddim_sample
    torch.manual_seed(0)
    den = _tiny_denoiser()
    torch.nn.init.normal_(den.shape.weight)
    shape = torch.randn(1, 8).expand(6, -1)
    run = lambda **kw: ddim_sample(den, shape, 20, generator=torch.Generator().manual_seed(1), **kw)  # noqa: E731
    plain, guided = run(), run(guidance=3.0)
    assert torch.allclose(run(guidance=3.0, guidance_t_max=1000), guided)
    assert torch.allclose(run(guidance=3.0, guidance_t_max=0), plain)
    part = run(guidance=3.0, guidance_t_max=500)
    assert not torch.allclose(part, plain) and not torch.allclose(part, guided)


def test_one_condition_row_broadcasts_over_the_samples():
    """The samplers run the conditioning path once when all samples share one cloud."""
    from graspapp.models.graspldm import _shared_condition, guided_eps
    torch.manual_seed(0)
    den = _tiny_denoiser(num_tasks=3)
    z, shape, task = torch.randn(7, 4), torch.randn(1, 8).expand(7, -1), torch.full((7,), 2)
    one_shape, one_task = _shared_condition(shape, task)
    assert one_shape.shape == (1, 8) and one_task.tolist() == [2]
    assert _shared_condition(torch.randn(7, 8), task)[0].shape == (7, 8)
    with torch.no_grad():
        for w in (1.0, 2.5):
            for tk, otk in ((None, None), (task, one_task)):
                full = guided_eps(den, z, torch.full((7,), 500), shape, tk, w)
                assert torch.allclose(guided_eps(den, z, torch.full((1,), 500), one_shape, otk, w), full, atol=1e-6)


def test_standardised_latents_are_learnt_at_their_own_scale():
    """A denoiser given the latents' statistics diffuses in unit-variance space and samples
    back at the latents' scale: latents with std 3 and 0.05 around (2, -1) come back with
    those moments (without the statistics the same training misses the spread by far)."""
    import torch

    from graspapp.models.graspldm import GraspLDMConfig, LatentDenoiser, diffusion_loss, ddim_sample

    torch.manual_seed(0)
    cfg = GraspLDMConfig(latent_dim=2, shape_dim=8, denoiser_width=64, denoiser_blocks=2, beta_start=1e-4,
                         beta_end=0.02)
    mean, std = torch.tensor([2.0, -1.0]), torch.tensor([3.0, 0.05])

    def train(stats: bool) -> torch.Tensor:
        torch.manual_seed(0)
        den = LatentDenoiser(cfg)
        if stats:
            den.latent_mean.copy_(mean)
            den.latent_std.copy_(std)
        opt = torch.optim.Adam(den.parameters(), 3e-3)
        shape = torch.zeros(256, 8)
        for _ in range(400):
            z0 = mean + std * torch.randn(256, 2)
            loss = diffusion_loss(den, z0, shape)
            opt.zero_grad()
            loss.backward()
            opt.step()
        return ddim_sample(den.eval(), torch.zeros(2000, 8), 50, generator=torch.Generator().manual_seed(1))

    z = train(stats=True)
    assert ((z.mean(0) - mean).abs() < 0.3 * std).all() and torch.allclose(z.std(0), std, rtol=0.25), (
        z.mean(0), z.std(0))
    raw = train(stats=False)
    assert not torch.allclose(raw.std(0), std, rtol=0.25)
