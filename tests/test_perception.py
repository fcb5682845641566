import numpy as np
import pytest

from graspapp.errors import InputError
from graspapp.perception import PerceptionConfig, mirrored_far_side, observation_to_cloud, support_columns
from graspapp.types import Observation


def box_surface_distance(points, half, centre):
    """Distance of points to the surface of an axis-aligned box."""
    q = np.abs(points - centre) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(q.max(axis=1), 0)
    return np.abs(outside + inside)


def test_cloud_lies_on_the_rendered_box(box_scene):
    obs, half, centre = box_scene
    res = observation_to_cloud(obs, PerceptionConfig(num_points=512))
    assert len(res.cloud_cam) == 512 and res.cloud_world.frame == "world"
    d = box_surface_distance(res.cloud_world.points, half, centre)
    assert np.percentile(d, 95) < 0.003 and d.max() < 0.008
    # normals face the camera
    to_cam = -res.cloud_cam.points / np.linalg.norm(res.cloud_cam.points, axis=1, keepdims=True)
    assert (np.einsum("ij,ij->i", res.cloud_cam.normals, to_cam) > 0).mean() > 0.99


def test_cloud_with_depth_noise_stays_within_a_few_mm(box_scene):
    from graspapp.sim.camera import depth_noise
    obs, half, centre = box_scene
    noisy = Observation(depth_noise(obs.depth, np.random.default_rng(0)), obs.mask, obs.intrinsics, obs.T_world_cam)
    d = box_surface_distance(observation_to_cloud(noisy).cloud_world.points, half, centre)
    assert np.median(d) < 0.003


def test_support_columns_fill_the_unseen_side_inside_the_box(box_scene):
    """The camera sees the box's top and two sides; the columns under the top reach the
    two hidden sides' lower halves and stay inside the box."""
    obs, half, centre = box_scene
    seen = observation_to_cloud(obs).cloud_world.points
    cols = support_columns(seen, support_z=0.0)
    q = np.abs(cols - centre) - half
    assert len(cols) > len(seen) and q.max() < 0.004  # inside, up to the depth noise and the cell
    far_low = lambda p: ((p[:, 0] > half[0] - 0.006) & (p[:, 2] < centre[2])).sum()
    assert far_low(seen) == 0 and far_low(cols) > 10
    assert cols[:, 2].min() >= 0.004 - 1e-9  # the clearance above the support
    assert support_columns(np.zeros((0, 3)), 0.0).shape == (0, 3)


def test_the_mirrored_far_side_lies_on_the_hidden_faces_of_the_box(box_scene):
    """The camera sees the box's top and two sides; their reflection through the centre the
    view allows lies on the box (within a few mm), behind what was seen, and reaches the two
    hidden sides down to the support."""
    obs, half, centre = box_scene
    cloud = observation_to_cloud(obs).cloud_world
    assert np.allclose(cloud.viewpoint, obs.T_world_cam[:3, 3])   # the camera's origin, carried to the world frame
    far = mirrored_far_side(cloud.points, cloud.viewpoint)
    assert len(far) > 0.8 * len(cloud)
    d = box_surface_distance(far, half, centre)
    assert np.median(d) < 0.004 and np.percentile(d, 90) < 0.01
    far_low = lambda p: ((p[:, 0] > half[0] - 0.006) & (p[:, 2] < centre[2])).sum()
    assert far_low(cloud.points) == 0 and far_low(far) > 10
    assert far[:, 2].min() > -0.005                               # not through the support
    assert mirrored_far_side(np.zeros((0, 3)), np.zeros(3)).shape == (0, 3)
    with pytest.raises(InputError, match="viewpoint lies at the cloud's centroid"):
        mirrored_far_side(np.eye(3), np.full(3, 1 / 3))


def test_camera_and_world_clouds_agree(box_scene):
    obs, _, _ = box_scene
    res = observation_to_cloud(obs)
    back = res.cloud_cam.transformed(obs.T_world_cam, "world").points
    assert np.allclose(back, res.cloud_world.points)


def test_empty_mask_is_a_clear_error(box_scene):
    obs, _, _ = box_scene
    with pytest.raises(InputError, match="mask has 0 pixels"):
        observation_to_cloud(Observation(obs.depth, np.zeros_like(obs.mask), obs.intrinsics, obs.T_world_cam))


def test_millimetre_depth_is_refused(box_scene):
    obs, _, _ = box_scene
    with pytest.raises(InputError, match="millimetres"):
        observation_to_cloud(Observation(obs.depth * 1000, obs.mask, obs.intrinsics, obs.T_world_cam))


def test_nan_and_zero_depth_are_missing_readings(box_scene):
    obs, _, _ = box_scene
    depth = obs.depth.copy()
    depth[obs.mask] = np.nan
    with pytest.raises(InputError, match="have depth"):
        observation_to_cloud(Observation(depth, obs.mask, obs.intrinsics, obs.T_world_cam))
    depth = obs.depth.copy()
    rows = np.nonzero(obs.mask.any(axis=1))[0]
    depth[rows[: len(rows) // 2]] = 0.0  # half the object has no reading
    res = observation_to_cloud(Observation(depth, obs.mask, obs.intrinsics, obs.T_world_cam))
    assert np.isfinite(res.cloud_world.points).all()
