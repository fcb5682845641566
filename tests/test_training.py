"""Training plumbing on a tiny dataset: every stage runs, resumes to identical weights,
saves safetensors that the generators and ranker load; evaluation commands run end to end."""

import hashlib
import json
import os

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from graspapp.config import from_dict
from graspapp.errors import ConfigError
from graspapp.data.generate import DataPreset, generate
from graspapp.data.render import render_dataset
from graspapp.training.stages import TrainConfig, synthetic_negatives, train_stage

TINY = {"num_points": 128, "threads": 1, "cache_clouds": 2, "classifier_crop": 32,
        "model": {"shape_dim": 16, "latent_dim": 4, "vae_width": 16, "vae_blocks": 1, "pvcnn_hidden": 32,
                  "pvcnn_channels": [8, 8], "pvcnn_resolutions": [8, 4], "denoiser_width": 32,
                  "denoiser_blocks": 1},
        "vae": {"steps": 6, "batch": 2, "grasps_per_object": 8, "log_every": 2, "save_every": 3},
        "ddm": {"steps": 4, "batch": 16, "grasps_per_object": 8, "log_every": 2},
        "task": {"steps": 4, "batch": 16, "grasps_per_object": 8, "log_every": 2},
        "classifier": {"steps": 4, "batch": 2, "grasps_per_object": 8, "log_every": 2}}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("tds")
    generate(DataPreset(families=("cube", "cylinder"), objects_per_family=3, candidates_per_object=30,
                        test_fraction=0.4), out)
    render_dataset(out, views=2)
    return out


def _cfg(data, **over):
    d = json.loads(json.dumps(TINY))
    d.update(data=str(data), **over)
    return from_dict(TrainConfig, d)


@pytest.fixture(scope="module")
def run(dataset, tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    cfg = _cfg(dataset)
    for stage in ("vae", "ddm", "task", "classifier"):
        train_stage(cfg, stage, run)
    return run


def test_vae_init_starts_from_those_weights_and_refuses_another_vae(dataset, run, tmp_path, monkeypatch):
    """vae_init: at learning rate 0 the trained VAE is the one it started from, and the card
    and the exported model card name it; a VAE of another shape is a one-line error naming
    the field."""
    import graspapp.training.export as export
    cfg = _cfg(dataset, vae_init=str(run), vae=dict(TINY["vae"], lr=0.0))
    train_stage(cfg, "vae", tmp_path / "warm")
    start, warm = load_file(run / "vae.safetensors"), load_file(tmp_path / "warm" / "vae.safetensors")
    assert start.keys() == warm.keys() and all(torch.equal(start[k], warm[k]) for k in start)
    init = json.loads((tmp_path / "warm" / "vae.json").read_text())["vae_init"]
    assert init == {"weights": str(run), "sha256": hashlib.sha256((run / "vae.safetensors").read_bytes()).hexdigest()}
    monkeypatch.setattr(export, "WEIGHTS_DIR", tmp_path / "weights")
    assert init["sha256"] in (export.export_weights(tmp_path / "warm", "warm", []) / "MODEL_CARD.md").read_text()
    other = _cfg(dataset, vae_init=str(run), model=dict(TINY["model"], latent_dim=TINY["model"]["latent_dim"] + 1))
    with pytest.raises(ConfigError, match="model.latent_dim"):
        train_stage(other, "vae", tmp_path / "other")


def test_every_stage_writes_weights_card_metrics(run):
    for stage in ("vae", "ddm", "task", "classifier"):
        card = json.loads((run / f"{stage}.json").read_text())
        assert card["steps_done"] == card["steps"] and card["config"]["seed"] == 0
        assert (run / f"{stage}_loss.png").stat().st_size > 0
        rows = (run / f"{stage}_metrics.csv").read_text().strip().splitlines()
        assert rows[0].startswith("step,loss") and len(rows) >= 3
        assert all(torch.isfinite(t).all() for t in load_file(run / f"{stage}.safetensors").values())


def test_classifier_learns_from_the_runs_own_labelled_samples(dataset, run, tmp_path):
    import shutil

    from graspapp.training.datasets import GraspDataset
    for f in ("vae.json", "vae.safetensors", "ddm.json", "ddm.safetensors"):
        shutil.copy(run / f, tmp_path / f)
    train_stage(_cfg(dataset, generated_grasps=3, generated_fraction=0.5), "classifier", tmp_path)
    card = json.loads((tmp_path / "classifier.json").read_text())
    files = sorted((tmp_path / "classifier_generated").glob("*.npz"))
    arrays = [np.load(f) for f in files]
    assert len(files) == card["train_objects"] and all(a["poses"].shape == (2, 3, 4, 4) for a in arrays)
    assert set(np.unique(np.concatenate([a["success"].ravel() for a in arrays]))) <= {0.0, 1.0}
    assert 0 <= card["generated"]["positive_rate"] <= 1 and card["generated"]["grasps"] == 6 * len(files)
    # half of each item's grasps are the generated ones, labels included
    ds = GraspDataset(dataset, "train", "single", 128, 8, positive_fraction=0.5, augment=False,
                      generated={k: np.stack([a[k] for a in arrays]) for k in ("poses", "success")},
                      generated_fraction=0.5)
    it = ds[0]
    gen = arrays[0]["poses"].reshape(-1, 4, 4)
    first = it["poses"][:4].astype(np.float64)
    first[:, :3, 3] += it["centroid"]
    assert all(np.abs(gen - p).max(axis=(1, 2)).min() < 1e-5 for p in first)
    assert np.isnan(it["widths"][:4]).all() and (it["regions"][:4] == -1).all()


def test_generated_grasps_need_the_runs_graspldm(dataset, tmp_path):
    from graspapp.errors import InputError
    with pytest.raises(InputError, match="train ddm"):
        train_stage(_cfg(dataset, generated_grasps=3), "classifier", tmp_path)


def test_ddm_refuses_an_unfinished_or_another_vae(dataset, run, tmp_path):
    import shutil

    from graspapp.errors import InputError
    for f in ("vae.json", "vae.safetensors", "ddm_cache.safetensors"):
        shutil.copy(run / f, tmp_path / f)
    card = json.loads((tmp_path / "vae.json").read_text())
    (tmp_path / "vae.json").write_text(json.dumps({**card, "steps_done": card["steps"] - 1}))
    with pytest.raises(InputError, match="unfinished"):
        train_stage(_cfg(dataset), "ddm", tmp_path)
    (tmp_path / "vae.json").write_text(json.dumps(card))
    train_stage(_cfg(dataset), "ddm", tmp_path)  # the cache of the same VAE is used
    weights = load_file(tmp_path / "vae.safetensors")
    name = next(iter(weights))
    weights[name] = weights[name] + 1e-3  # a retrained VAE, its card naming the new weights
    save_file(weights, tmp_path / "vae.safetensors")
    import hashlib
    card["weights_sha256"] = hashlib.sha256((tmp_path / "vae.safetensors").read_bytes()).hexdigest()
    (tmp_path / "vae.json").write_text(json.dumps(card))
    with pytest.raises(InputError, match="another VAE"):
        train_stage(_cfg(dataset), "ddm", tmp_path)
    # a cache from before the hash was recorded: older than the VAE weights means another VAE
    cache = tmp_path / "ddm_cache.safetensors"
    save_file(load_file(cache), cache)
    os.utime(cache, (0, 0))
    with pytest.raises(InputError, match="another VAE"):
        train_stage(_cfg(dataset), "ddm", tmp_path)


def test_weights_that_are_not_their_cards_are_refused(run, tmp_path):
    """A crash between writing the weights and the card (or a hand-copied file) leaves a
    pair that does not match: loading refuses it."""
    import shutil

    from graspapp.errors import InputError
    from graspapp.models.checkpoint import load_part
    for f in ("vae.json", "vae.safetensors"):
        shutil.copy(run / f, tmp_path / f)
    load_part(tmp_path, "vae")
    w = load_file(tmp_path / "vae.safetensors")
    save_file({k: v * 0 for k, v in w.items()}, tmp_path / "vae.safetensors")
    with pytest.raises(InputError, match="not the file its card"):
        load_part(tmp_path, "vae")


def test_interrupted_vae_resumes_to_the_same_weights(dataset, run, tmp_path):
    cfg = _cfg(dataset)
    short = from_dict(TrainConfig, {**json.loads(json.dumps(TINY)), "data": str(dataset),
                                    "vae": {**TINY["vae"], "steps": 6, "save_every": 3}})
    # stop after the step-3 checkpoint: train 3 steps with the full schedule's length, then resume
    import graspapp.training.trainer as trainer
    real_fit = trainer.fit

    def stop_at_3(objective, batch_fn, run_dir, stage, **kw):
        def bf(step, rank):
            if step == 3:
                raise KeyboardInterrupt
            return batch_fn(step, rank)
        return real_fit(objective, bf, run_dir, stage, **kw)

    import graspapp.training.stages as stages
    stages.fit = stop_at_3
    try:
        with pytest.raises(KeyboardInterrupt):
            train_stage(short, "vae", tmp_path)
    finally:
        stages.fit = real_fit
    assert json.loads((tmp_path / "vae.json").read_text())["steps_done"] == 3
    train_stage(cfg, "vae", tmp_path)
    a, b = load_file(tmp_path / "vae.safetensors"), load_file(run / "vae.safetensors")
    assert all(torch.allclose(a[k], b[k], atol=1e-6) for k in a)


def test_generators_and_ranker_load_the_run(run):
    from graspapp.generators import make_generator
    from graspapp.ranking import make_ranker
    from graspapp.robots import load_gripper
    from graspapp.types import PointCloud
    g = load_gripper("franka_hand")
    cloud = PointCloud(np.random.default_rng(0).normal(0, 0.03, (500, 3)) + [0.4, 0.0, 0.1], "world")
    for name, opts in [("graspldm", {"sampler": "ddim", "steps": 10}), ("graspldm", {"sampler": "dpmsolver++"}),
                       ("graspldm", {"task": "top", "steps": 10}), ("graspldm", {"task": "body", "guidance": 3.0}),
                       ("graspvae", {})]:
        gs = make_generator(name, g, weights=str(run), **opts).generate(cloud, 20, seed=3)
        again = make_generator(name, g, weights=str(run), **opts).generate(cloud, 20, seed=3)
        assert len(gs) == 20 and gs.frame == "world" and gs.gripper == "franka_hand"
        assert np.allclose(gs.poses, again.poses)                     # seeded
        assert (gs.widths >= 0).all() and (gs.widths <= g.max_width).all()
    scored = make_ranker("classifier", g, weights=str(run)).score(cloud, gs)
    assert ((scored.scores >= 0) & (scored.scores <= 1)).all()


def test_missing_weights_and_bad_options_are_one_line_errors(run):
    from graspapp.errors import InputError
    from graspapp.generators import make_generator
    from graspapp.robots import load_gripper
    g = load_gripper("franka_hand")
    with pytest.raises(InputError, match="no weights"):
        make_generator("graspldm", g, weights="/nonexistent")
    with pytest.raises(InputError, match="unknown sampler"):
        make_generator("graspldm", g, weights=str(run), sampler="euler")
    with pytest.raises(InputError, match="guidance must be a number"):
        make_generator("graspldm", g, weights=str(run), guidance=-1.0)
    with pytest.raises(InputError, match="clearance must be"):
        make_generator("graspldm", g, weights=str(run), clearance=0.05)


def test_generator_specs_name_sampler_options_and_guidance():
    from graspapp.errors import InputError
    from graspapp.evaluation import generator_options
    assert generator_options("graspldm:ddim@1") == ("graspldm", {"sampler": "ddim", "guidance": 1.0})
    assert generator_options("graspldm:dpmsolver++:clearance=0@2") == \
        ("graspldm", {"sampler": "dpmsolver++", "clearance": 0.0, "guidance": 2.0})
    assert generator_options("antipodal") == ("antipodal", {})
    with pytest.raises(InputError, match="not option=number"):
        generator_options("graspldm:clearance=wide")


def test_shape_guidance_is_the_default_only_where_the_ddm_learnt_it(run, tmp_path):
    import shutil

    from graspapp.errors import InputError
    from graspapp.generators import make_generator
    from graspapp.generators.learned import SHAPE_GUIDANCE
    from graspapp.robots import load_gripper
    g = load_gripper("franka_hand")
    assert json.loads((run / "ddm.json").read_text())["config"]["shape_dropout"] == 0.1
    assert make_generator("graspldm", g, weights=str(run)).guidance == SHAPE_GUIDANCE
    assert make_generator("graspldm", g, weights=str(run), guidance=1.0).guidance == 1.0
    assert make_generator("graspldm", g, weights=str(run)).guidance_t_max == 300
    assert make_generator("graspldm", g, weights=str(run), task="top").guidance_t_max is None
    with pytest.raises(InputError, match="guidance_t_max must be a positive whole number"):
        make_generator("graspldm", g, weights=str(run), guidance_t_max=0.5)
    for f in ("vae.json", "vae.safetensors", "ddm.safetensors"):
        shutil.copy(run / f, tmp_path / f)
    card = json.loads((run / "ddm.json").read_text())
    card["config"]["shape_dropout"] = 0.0
    (tmp_path / "ddm.json").write_text(json.dumps(card))
    assert make_generator("graspldm", g, weights=str(tmp_path)).guidance == 1.0
    with pytest.raises(InputError, match="guidance needs a ddm model trained with shape_dropout"):
        make_generator("graspldm", g, weights=str(tmp_path), guidance=2.0)


def test_families_keep_only_those_categories(dataset, tmp_path):
    """families (the curriculum's first stage): only the split's objects of those manifest
    categories, "primitive" for all primitive families; a family the data lacks, or a
    dataset without a manifest, is a one-line error."""
    import shutil
    from graspapp.errors import InputError
    from graspapp.training.datasets import GraspDataset, split_files
    train = split_files(dataset, "train")
    cubes = split_files(dataset, "train", families=["cube"])
    assert cubes and all(f.name.startswith("cube_") for f in cubes)
    assert set(cubes) < set(train) and split_files(dataset, "train", families=["primitive"]) == train
    with pytest.raises(InputError, match=r"families \['mug_handled'\] are not in"):
        split_files(dataset, "train", families=["mug_handled"])
    bare = tmp_path / "bare"
    shutil.copytree(dataset, bare)
    (bare / "manifest.json").unlink()
    with pytest.raises(InputError, match="manifest.json"):
        split_files(bare, "train", families=["cube"])
    ds = GraspDataset(dataset, "train", "full", 256, 4, families=["cube"])
    assert ds.files == cubes


def test_single_view_without_renders_is_refused(tmp_path):
    from graspapp.errors import InputError
    (tmp_path / "splits.json").write_text('{"train": [], "test": []}')
    with pytest.raises(InputError, match="graspapp data render"):
        train_stage(_cfg(tmp_path, view="single"), "vae", tmp_path / "run")


def test_synthetic_negatives_move_only_successes():
    rng = np.random.default_rng(0)
    poses = np.tile(np.eye(4), (200, 1, 1))
    label = (np.arange(200) % 2).astype(np.float32)
    p2, y2 = synthetic_negatives(poses, label, 0.5, rng)
    moved = np.abs(p2 - poses).max(axis=(1, 2)) > 1e-9
    assert not moved[label == 0].any() and (y2[moved] == 0).all() and 30 < moved.sum() < 70
    shift = np.linalg.norm(p2[moved, :3, 3], axis=1)
    assert (shift >= 0.03 - 1e-9).all() and (shift <= 0.11 + 1e-9).all()


def test_eval_commands_write_summaries(dataset, run, tmp_path):
    from graspapp.evaluation import EvalSettings, emd_eval, passes_filter, success_eval, task_eval
    from graspapp.training.datasets import split_files

    st = EvalSettings(view="full", clouds=2, grasps=6, weights=str(run), split="train")
    s = success_eval(dataset, ["graspldm:ddim", "antipodal"], st, workers=1)
    files = split_files(dataset, "train")
    assert s["objects"] == len(files)                           # every object is reported ...
    assert s["filtered_out"] == sum(not passes_filter(f) for f in files)   # ... the filter's count beside it
    assert all(len(r["generators"]["antipodal"]["per_cloud"]) == 2 for r in s["per_object"])
    # the analytic baseline on full clouds of cubes and cylinders: most of its grasps hold
    assert s["generators"]["antipodal"]["median"] > 0.5, s["generators"]["antipodal"]
    e = emd_eval(dataset, ["antipodal"], st, resamples=1)
    assert 0 < e["generators"]["antipodal"]["median"] < 2.5   # cost per grasp: metres + (1 - cos), at most 2 for the angle
    t = task_eval(dataset, st)
    assert 0 <= t["precision"] <= 1 and set(t["per_task"]) == {"top", "body", "bottom"}


def test_recon_ceiling_tests_the_datasets_positives_in_the_clouds_frames(dataset, run):
    """graspvae:recon with the VAE replaced by an identity: the dataset's own positives, moved
    into each rotated cloud's frame, through the grasp vector and back, must hold as labelled."""
    from graspapp import evaluation
    from graspapp.data.acronym import read_acronym
    from graspapp.evaluation import RECON, EvalSettings, success_eval
    from graspapp.training.datasets import split_files

    gen = evaluation._generator(RECON, str(run))

    class Identity:
        cfg = gen.vae.cfg

        def encode_shape(self, pts):
            return torch.zeros(1, 1)

        def encode(self, v, shape, w):
            return torch.cat([v, torch.nan_to_num(w, nan=0.04)[:, None]], 1), None

        def decode(self, z, shape):
            return z[:, :6], z[:, 6]

    trained, gen.vae = gen.vae, Identity()
    try:
        st = EvalSettings(view="full", clouds=2, grasps=6, weights=str(run), split="train", ranker="")
        s = success_eval(dataset, [RECON], st, workers=1)
    finally:
        gen.vae = trained
    files = split_files(dataset, "train")
    held = [r["generators"][RECON]["success"] for r, f in zip(s["per_object"], files) if read_acronym(f).success.any()]
    assert len(held) >= 3 and np.mean(held) > 0.95, held


def test_eval_top_k_tests_what_the_rank_stage_keeps(dataset, monkeypatch):
    """top-1 / top-10 are the floating-gripper success of the grasps the pipeline's rank
    stage keeps: a ranker that keeps none scores 0 however good the raw grasps are, and an
    unknown ranker is refused before any object is evaluated."""
    from dataclasses import replace

    from graspapp.errors import InputError
    from graspapp.evaluation import EvalSettings, success_eval
    from graspapp.ranking.rankers import REGISTRY, AnalyticRanker

    class KeepsNothing(AnalyticRanker):
        default_threshold = 0.5

        def score(self, cloud, grasps, hidden=None):
            return grasps.with_scores(np.zeros(len(grasps)))

    REGISTRY.names()
    monkeypatch.setitem(REGISTRY._factories, "keeps_nothing", KeepsNothing)
    st = EvalSettings(view="full", clouds=1, grasps=20, split="train")
    rows = {name: [r["generators"]["antipodal"] for r in success_eval(dataset, ["antipodal"], replace(st, ranker=name),
                                                                        workers=1)["per_object"]]
            for name in ("analytic", "keeps_nothing")}
    assert all(0 < r["kept"] <= 20 and 0 <= r["top10"] <= 1 for r in rows["analytic"])
    assert np.mean([r["success"] for r in rows["keeps_nothing"]]) > 0.3
    assert all(r["kept"] == r["top1"] == r["top10"] == 0 for r in rows["keeps_nothing"])
    with pytest.raises(InputError, match="unknown ranker 'nope'"):
        success_eval(dataset, ["antipodal"], replace(st, ranker="nope"), workers=1)


def test_se3_emd_is_the_assignment_cost():
    from scipy.spatial.transform import Rotation

    from graspapp.evaluation import se3_emd
    rng = np.random.default_rng(0)
    T = np.tile(np.eye(4), (6, 1, 1))
    T[:, :3, :3] = Rotation.random(6, random_state=0).as_matrix()
    T[:, :3, 3] = rng.uniform(-0.5, 0.5, (6, 3))
    assert se3_emd(T, T[rng.permutation(6)]) == pytest.approx(0.0, abs=1e-12)    # order does not matter
    moved = T.copy()
    moved[:, :3, 3] += [0.01, 0, 0]
    assert se3_emd(T, moved) == pytest.approx(0.01, abs=1e-9)                   # 1 cm each
    turned = T.copy()
    turned[:, :3, :3] = T[:, :3, :3] @ Rotation.from_euler("z", 60, degrees=True).as_matrix()
    assert se3_emd(T, turned) == pytest.approx(0.5, abs=1e-9)                   # 1 - cos 60 deg


def test_ddp_trains_on_two_cpu_processes(dataset, tmp_path):
    import subprocess
    import sys
    overrides = []
    for k, v in {"data": str(dataset), "num_points": 128, "threads": 1, "vae.steps": 2, "vae.log_every": 1,
                 "vae.batch": 2, "vae.grasps_per_object": 8, "model.vae_width": 16, "model.vae_blocks": 1,
                 "model.pvcnn_channels": "[8,8]", "model.pvcnn_hidden": 32}.items():
        overrides += ["--set", f"{k}={v}"]
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "-m", "graspapp.cli.main",
           "train", "vae", "--out", str(tmp_path), *overrides]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    card = json.loads((tmp_path / "vae.json").read_text())
    assert card["world_size"] == 2 and card["steps_done"] == 2 and "[vae 2/2]" in r.stderr


def test_export_copies_finished_stages_and_refuses_unfinished(run, tmp_path, monkeypatch):
    import shutil

    import graspapp.training.export as export
    from graspapp.errors import InputError
    monkeypatch.setattr(export, "WEIGHTS_DIR", tmp_path / "weights")
    dest = export.export_weights(run, "tiny", [])
    assert sorted(p.name for p in dest.glob("*.safetensors")) == [f"{s}.safetensors" for s in sorted(export.PARTS)]
    assert "| vae |" in (dest / "MODEL_CARD.md").read_text()
    half = tmp_path / "half"
    half.mkdir()
    for f in ("vae.json", "vae.safetensors"):
        shutil.copy(run / f, half / f)
    card = json.loads((half / "vae.json").read_text())
    (half / "vae.json").write_text(json.dumps({**card, "steps_done": 3}))
    with pytest.raises(InputError, match=r"unfinished stages: vae \(step 3 of 6\)"):
        export.export_weights(half, "half", [])
