"""The learned COM predictor: seeded data, shipped weights, bit-stable numpy inference,
the `ComPredictor` protocol, no torch at run time, and `--com learned` on the CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import regrasp
import pytest

from regrasp.analysis import AnalysisSettings, analyze, head_camera_pose
from regrasp.cli import main
from regrasp.errors import InvalidArgumentError
from regrasp.learning.dataset import FETCH_HEAD_EYE, HIDDEN_DRAWS, geometric_median, make_dataset, make_sample, view_scene
from regrasp.learning.features import N_POINTS, canonical_view
from regrasp.learning.network import ComNetwork
from regrasp.learning.objects import FAMILIES, make_object
from regrasp.learning.predictor import LearnedComPredictor
from regrasp.perception import ComPredictor, TableCompletionComPredictor, table_plane_from_spec, true_center_of_mass
from regrasp.scene import Scene
from regrasp.perception.camera import default_camera_pose, simulate_depth_camera

from conftest import shared_path

ROOT = Path(__file__).resolve().parents[1]
HAMMER = shared_path("scenes", "rearrange-hammer-far.json")  # steel head, wooden handle: the hammer
CEREAL = shared_path("scenes", "direct-cereal.json")  # a uniform box


def _fixed_points() -> np.ndarray:
    """A fixed canonical input (N_POINTS, 3), decimetres: a hammer-like T of heights."""
    k = np.arange(N_POINTS, dtype=np.float64)
    x = (k / (N_POINTS - 1)) * 3.0 - 1.5
    y = np.where(x > 1.2, np.sin(k) * 0.5, np.sin(k) * 0.12)
    z = np.where(x > 1.2, 0.34, 0.28)
    return np.column_stack([x, y, z])


# Offset (decimetres) the shipped weights give on `_fixed_points()`, as exact float64 bits.
PINNED_OFFSET_HEX = ['0x1.669d3f08a6e54p-1', '0x1.be0c0301fbe20p-12', '0x1.874d0749c26bfp-8']


def test_dataset_is_seeded_and_reproducible() -> None:
    a, b = make_sample(0, "train", 3), make_sample(0, "train", 3)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.label_m, b.label_m)
    assert a.family == b.family and a.uniform == b.uniform
    other = make_sample(1, "train", 3)
    assert not np.array_equal(a.points, other.points)
    ds = make_dataset(0, "train", 2, start=2)
    assert np.array_equal(ds.points[1], a.points) and np.array_equal(ds.labels_m[1], a.label_m)
    assert ds.points.shape == (2, N_POINTS, 3)


def test_hidden_draws_change_the_mass_but_not_what_the_camera_sees() -> None:
    """The same shape stream with two hidden streams: the same depth image, other COMs."""
    for family in ("hammer", "box", "bottle"):
        coms, clouds = [], []
        for hidden in (1, 2, 3):
            obj, _ = make_object(family, np.random.default_rng(11), hidden_rng=np.random.default_rng(hidden))
            spec = view_scene(obj, np.random.default_rng(5))
            start = spec.object.start
            camera = default_camera_pose(start[:3, 3], eye=FETCH_HEAD_EYE)
            obs = simulate_depth_camera(spec, camera, np.random.default_rng(0))
            clouds.append(obs.object_cloud.points)
            coms.append(true_center_of_mass(obj))
        assert all(c.shape == clouds[0].shape and np.allclose(c, clouds[0], atol=1e-6) for c in clouds[1:]), family  # split parts: ray rounding
        assert max(np.linalg.norm(c - coms[0]) for c in coms[1:]) > 1e-4, family


def test_samples_carry_their_hidden_draws_and_the_ideal_answer() -> None:
    sample = make_sample(0, "train", 3)
    assert sample.label_draws_m.shape == (HIDDEN_DRAWS, 3)
    assert np.array_equal(sample.label_draws_m[0], sample.label_m)
    draws = np.zeros((10, 3))
    draws[6:] = [0.02, 0.0, 0.0]  # uniform 6 times in 10: the ideal answer is the uniform one
    assert np.linalg.norm(geometric_median(draws)) < 1e-5
    sym = np.array([[0.01, 0.0, 0.0], [-0.01, 0.0, 0.0]])
    assert np.allclose(geometric_median(sym), 0.0, atol=1e-9)


def test_held_out_split_uses_families_or_sizes_training_never_sees() -> None:
    from regrasp.learning.objects import HELD_OUT_FAMILIES, TRAIN_FAMILIES

    train = {make_sample(0, "train", i).family for i in range(12)}
    assert train <= set(TRAIN_FAMILIES) and not (train & set(HELD_OUT_FAMILIES))
    held = [make_sample(0, "held-out", i) for i in range(12)]
    assert any(s.family in HELD_OUT_FAMILIES for s in held)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_builds_with_mass_where_its_parts_are(family: str) -> None:
    obj, uniform = make_object(family, np.random.default_rng(7))
    assert obj.mass > 0 and all(p.mass > 0 for p in obj.parts)
    com = true_center_of_mass(obj)
    assert np.all(np.isfinite(com)) and com[2] > 0
    assert isinstance(uniform, bool)


def test_unknown_family_names_the_argument() -> None:
    with pytest.raises(InvalidArgumentError, match="family"):
        make_object("teapot", np.random.default_rng(0))


def test_shipped_weights_load_and_are_small() -> None:
    net = ComNetwork.load()
    params = sum(w.size + b.size for w, b in net.point_layers + net.head_layers)
    assert 1000 < params < 200_000
    assert all(w.dtype == np.float64 for w, _ in net.point_layers + net.head_layers)
    assert int(net.meta["n_points"]) == N_POINTS


def test_inference_is_bit_stable_on_a_fixed_input() -> None:
    net = ComNetwork.load()
    offset, variance = net.predict_symmetric(_fixed_points())
    again, _ = net.predict_symmetric(_fixed_points().copy())
    assert [v.hex() for v in offset] == [v.hex() for v in again]
    assert [float(v).hex() for v in offset] == PINNED_OFFSET_HEX
    assert np.all(variance > 0)


def test_flip_average_makes_the_prediction_equivariant() -> None:
    net = ComNetwork.load()
    pts = _fixed_points()
    offset, _ = net.predict_symmetric(pts)
    flipped, _ = net.predict_symmetric(pts * np.array([-1.0, 1.0, 1.0]))
    assert np.allclose(flipped, offset * np.array([-1.0, 1.0, 1.0]), atol=1e-12)


def _camera_view(path: Path = HAMMER) -> tuple[np.ndarray, object, object]:
    scene = Scene.load(path)
    start = scene.object.start
    obs = simulate_depth_camera(scene.spec, head_camera_pose(scene, start[:3, 3]), np.random.default_rng(0))
    truth = start[:3, :3] @ true_center_of_mass(scene.object) + start[:3, 3]
    return truth, obs.object_cloud, table_plane_from_spec(scene.table)


def test_predictor_is_a_com_predictor_and_beats_the_centroid_on_a_hammer() -> None:
    predictor = LearnedComPredictor()
    assert isinstance(predictor, ComPredictor)
    truth, cloud, plane = _camera_view()
    com = predictor(cloud, plane)
    assert com.shape == (3,) and np.all(np.isfinite(com))
    geometric = TableCompletionComPredictor()(cloud, plane)
    assert np.linalg.norm(com - truth) < 0.5 * np.linalg.norm(geometric - truth)
    assert np.linalg.norm(com - truth) < 0.02
    est = predictor.last_estimate
    assert est is not None and np.array_equal(est.com_world, com)
    assert 0 < est.horizontal_sigma_m < 0.1
    assert np.allclose(est.covariance_world, est.covariance_world.T)
    assert np.array_equal(predictor(cloud, plane), com)  # deterministic


def test_a_uniform_box_keeps_the_centroid() -> None:
    """A box shape is uniform more often than not, so the answer is the centroid's (within 2 mm)."""
    truth, cloud, plane = _camera_view(CEREAL)
    learned = LearnedComPredictor()(cloud, plane)
    geometric = TableCompletionComPredictor()(cloud, plane)
    assert np.linalg.norm(learned - truth) <= np.linalg.norm(geometric - truth) + 0.002


def test_canonical_view_puts_x_along_the_long_side() -> None:
    _, cloud, plane = _camera_view()
    view = canonical_view(cloud, plane)
    ext = np.ptp(view.points, axis=0)
    assert ext[0] > ext[1]
    assert np.allclose(view.rotation.T @ view.rotation, np.eye(3), atol=1e-12)
    assert np.allclose(view.rotation[:, 2], plane.normal)


def test_analysis_reports_the_learned_uncertainty() -> None:
    scene = Scene.load(HAMMER)
    out = analyze(scene, np.random.default_rng(0), settings=AnalysisSettings(com="learned"))
    truth = true_center_of_mass(scene.object)
    assert np.linalg.norm(out.com_object - truth) < 0.02
    assert out.com_sigma_m is not None and out.com_sigma_m > 0
    assert analyze(scene, np.random.default_rng(0)).com_sigma_m is None


def test_bad_com_choice_is_named() -> None:
    with pytest.raises(InvalidArgumentError, match="com"):
        AnalysisSettings(com="neural")  # type: ignore[arg-type]


def test_torch_is_never_imported_at_run_time() -> None:
    code = (
        "import sys, numpy as np\n"
        "import regrasp, regrasp.cli, regrasp.analysis, regrasp.learning.predictor as p\n"
        "import regrasp.learning.dataset, regrasp.learning.objects\n"
        "net = p.LearnedComPredictor().network\n"
        "net.predict_symmetric(np.ones((256, 3)))\n"
        "assert 'torch' not in sys.modules, 'torch imported'\n"
        "print('ok')\n"
    )
    src = str(Path(regrasp.__file__).resolve().parents[1])  # the regrasp under test: src/ or site-packages
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={"PYTHONPATH": src, "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "ok"


def test_cli_com_learned_on_a_scene(tmp_path: Path) -> None:
    out = tmp_path / "hammer.png"
    assert main(["-q", "grasps", str(HAMMER), "--com", "learned", "-o", str(out)]) == 0
    assert out.exists() and out.stat().st_size > 1000
