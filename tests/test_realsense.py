"""The RealSense adapter plays back a recording (made here with rs.software_device from a
rendered capture of the simulated cell) through pyrealsense2 itself: aligned depth in
metres, the device's intrinsics and depth scale, the pose from the arm; and the pipeline
runs on it offline."""

import numpy as np
import pytest

from hardware_sims import record_synthetic_d435

pytest.importorskip("pyrealsense2", reason="the realsense extra is not installed: pip install -e '.[test]'")


def test_a_recording_plays_back_through_the_adapter(box_scene, tmp_path):
    from graspapp.config import from_dict
    from graspapp.hardware.realsense import RealSenseCamera
    from graspapp.pipeline import Pipeline, PipelineConfig

    obs, half, centre = box_scene
    K = obs.intrinsics
    rgb = np.zeros((K.height, K.width, 3), np.uint8) if obs.rgb is None else obs.rgb
    rec = record_synthetic_d435(tmp_path / "capture.db3", obs.depth, rgb, K.fx, K.fy, K.cx, K.cy, frames=3)
    with RealSenseCamera(lambda: obs.T_world_cam, recording=rec) as cam:
        f = cam.capture()
        assert f.intrinsics == K and np.array_equal(f.T_world_cam, obs.T_world_cam)
        seen = obs.depth > 0
        # rs.align maps each depth pixel into the colour image: a few percent of the pixels
        # get none (holes, as on a real D435), the rest carry the depth to 1 mm
        both = seen & (f.depth > 0)
        assert both.sum() > 0.95 * seen.sum(), (both.sum(), seen.sum())
        err = np.abs(f.depth[both] - obs.depth[both])
        assert np.percentile(err, 95) <= 0.0006 and np.median(err) < 0.0004, np.percentile(err, [50, 95, 99])
        assert np.array_equal(f.rgb, rgb)
        frames = 1
        while True:                      # every recorded frame, then a clear end
            try:
                cam.capture()
                frames += 1
            except Exception as e:
                assert "recording may have ended" in str(e)
                break
        assert frames >= 2
    pipe = Pipeline(from_dict(PipelineConfig, {"generator": {"name": "antipodal"}, "ranking": {"name": "analytic"}}))
    from graspapp.types import Observation
    proposal = pipe.propose(Observation(f.depth, obs.mask, f.intrinsics, f.T_world_cam, f.rgb), seed=0)
    assert proposal.failed is None and len(proposal.ranked) > 0


def test_a_missing_recording_is_one_line(tmp_path):
    from graspapp.errors import InputError
    from graspapp.hardware.realsense import RealSenseCamera

    with pytest.raises(InputError, match="does not exist"):
        RealSenseCamera(lambda: np.eye(4), recording=tmp_path / "none.db3")
