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
