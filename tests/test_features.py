"""CNN features: the weights are really ImageNet-pretrained, preprocessing and batching, the per-clip cache."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest
import skimage.data
import torch

from v2c_common.annotations import Annotation, write_annotations
from v2c_translator.dataset.loader import IMAGENET_MEAN_RGB, IITV2CDataset, pad_with_mean_frame, sample_uniform
from v2c_translator.features import (
    EXTRACTORS,
    FEATURE_DIM,
    HAND_INPUT,
    FeatureExtractor,
    FeatureStream,
    cache_dir,
    cache_split,
    cache_splits,
    extractors,
    main,
    onnx_session,
)
from v2c_translator.hand_crop import hand_boxes

# ImageNet-1k class indices (the standard 0-based order of the ILSVRC-2012 synsets; no installed
# package ships the class names, so the expected classes are written as index sets):
CATS = set(range(281, 286))  # tabby, tiger cat, Persian, Siamese, Egyptian cat
CUPS = {504, 967, 968}  # coffee mug, espresso, cup
ROCKETS = {657, 744, 812}  # missile, projectile, space shuttle
PHOTOS = {"chelsea": CATS, "coffee": CUPS, "rocket": ROCKETS}


@pytest.fixture(scope="module")
def lite0() -> FeatureExtractor:
    torch.set_num_threads(2)
    return FeatureExtractor("efficientnet-lite0", batch_size=4)


@pytest.mark.parametrize("name", [n for n, spec in EXTRACTORS.items() if spec.grid == 1])  # -grid3: same weights
def test_weights_are_imagenet_pretrained(name: str) -> None:
    """Real photographs shipped with scikit-image are classified into their ImageNet classes."""
    ext = FeatureExtractor(name)
    for photo, classes in PHOTOS.items():
        probs = ext.classify(getattr(skimage.data, photo)()[None, ..., :3])[0]
        top5 = np.argsort(-probs)[:5].tolist()
        if photo == "rocket":  # lite1's top-1 is 517 'crane' (the launch tower): ask for the top 5
            assert classes & set(top5), f"{name}: no rocket class in the top 5 {top5}"
        else:
            assert top5[0] in classes, f"{name} classified {photo} as ImageNet class {top5[0]}"
            assert probs[sorted(classes)].sum() > 0.5


def test_untrained_network_fails_the_photo_check() -> None:
    """The check above can fail: the same architecture with random weights does not pass it."""
    from efficientnet_lite_pytorch import EfficientNet

    torch.manual_seed(0)
    ext = FeatureExtractor("efficientnet-lite0")
    ext.net = EfficientNet.from_name("efficientnet-lite0").eval()
    hits = [int(ext.classify(getattr(skimage.data, p)()[None, ..., :3])[0].argmax()) in c for p, c in PHOTOS.items()]
    assert sum(hits) <= 1


def test_features_shape_batching_and_any_input_size(lite0: FeatureExtractor) -> None:
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (7, 120, 160, 3), dtype=np.uint8)
    f = lite0(frames)
    assert f.shape == (7, FEATURE_DIM) and f.dtype == np.float32 and np.isfinite(f).all()
    one_by_one = np.concatenate([lite0(frames[i : i + 1]) for i in range(7)])
    assert np.allclose(f, one_by_one, atol=1e-4)
    assert lite0(skimage.data.chelsea()[None]).shape == (1, FEATURE_DIM)  # 300x451, non-square
    assert not np.allclose(f[0], f[1])


def test_onnx_runtime_computes_the_torch_maps_from_a_graph_exported_once(tmp_path, monkeypatch) -> None:
    """The default runtime (ONNX Runtime) and PyTorch give the same maps, at the network's input
    size and at the hand window's; the graph is exported once per weights and read back after."""
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    monkeypatch.delenv("V2C_RUNTIME", raising=False)
    ort = FeatureExtractor("efficientnet-lite0-grid3-hand", batch_size=4)
    assert ort.runtime == "onnxruntime"
    pt = FeatureExtractor("efficientnet-lite0-grid3-hand", batch_size=4, net=ort.net, runtime="torch")
    assert not ort.shares_maps_with(pt)  # different runtimes: each runs its own pass
    frames = np.random.default_rng(3).integers(0, 256, (6, 120, 160, 3), dtype=np.uint8)
    for size in (None, HAND_INPUT):
        a, b = ort.maps(frames, size)[0], pt.maps(frames, size)[0]
        assert a.shape == b.shape and a.dtype == torch.float32
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(ort(frames), pt(frames), rtol=1e-4, atol=1e-4)
    files = list((tmp_path / "cache" / "onnx").glob("*.onnx"))
    assert len(files) == 1
    stamp = files[0].stat().st_mtime_ns
    again = FeatureExtractor("efficientnet-lite0", batch_size=4)  # a new network object, the same weights
    assert onnx_session(again.net) is not onnx_session(ort.net)
    np.testing.assert_array_equal(again(frames), FeatureExtractor("efficientnet-lite0", net=ort.net)(frames))
    assert list((tmp_path / "cache" / "onnx").glob("*.onnx")) == files and files[0].stat().st_mtime_ns == stamp
    torch.manual_seed(0)
    from efficientnet_lite_pytorch import EfficientNet

    other = FeatureExtractor("efficientnet-lite0", net=EfficientNet.from_name("efficientnet-lite0").eval())
    assert not np.allclose(other(frames), again(frames), atol=1e-2)  # other weights: another graph
    assert len(list((tmp_path / "cache" / "onnx").glob("*.onnx"))) == 2


def test_onnx_graph_runs_from_memory_when_the_cache_cannot_be_written(tmp_path, monkeypatch, lite0) -> None:
    (tmp_path / "a_file").write_text("")
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "a_file" / "cache"))  # mkdir under a file fails
    ext = FeatureExtractor("efficientnet-lite0", batch_size=4)
    frames = np.random.default_rng(4).integers(0, 256, (2, 64, 64, 3), dtype=np.uint8)
    np.testing.assert_allclose(ext(frames), lite0(frames), rtol=1e-4, atol=1e-4)


def test_runtime_choice_and_its_errors(monkeypatch, lite0: FeatureExtractor) -> None:
    monkeypatch.setenv("V2C_RUNTIME", "torch")
    assert FeatureExtractor("efficientnet-lite0", net=lite0.net).runtime == "torch"
    monkeypatch.setenv("V2C_RUNTIME", "tensorrt")
    with pytest.raises(ValueError, match="V2C_RUNTIME='tensorrt'"):
        FeatureExtractor("efficientnet-lite0", net=lite0.net)
    with pytest.raises(ValueError, match="unknown runtime 'tvm'"):
        FeatureExtractor("efficientnet-lite0", net=lite0.net, runtime="tvm")
    with pytest.raises(ValueError, match="runs on the CPU"):
        FeatureExtractor("efficientnet-lite0", device="cuda", net=lite0.net, runtime="onnxruntime")


def test_grid_pooling_layout_and_it_tells_a_mirrored_frame_apart(lite0: FeatureExtractor) -> None:
    """Global pooling barely changes when the frame is mirrored (which hand moved is lost); the
    3×3 grid keeps where things are. The grid is channel-major, cells row-major."""
    grid = FeatureExtractor("efficientnet-lite0-grid3", batch_size=4)
    assert grid.dim == 9 * FEATURE_DIM and grid.padding_feature.shape == (grid.dim,)
    cols = torch.arange(7.0).expand(2, FEATURE_DIM, 7, 7)  # value = column index of the 7x7 map
    cells = grid.pool(cols).reshape(2, FEATURE_DIM, 3, 3)
    assert np.allclose(cells[:, :, 0], [1.0, 3.0, 5.0]) and np.allclose(cells[:, :, :, 1], 3.0)
    frame = np.full((224, 224, 3), 120, np.uint8)  # the cat in the left half of a grey frame ...
    frame[56:168, :112] = cv2.resize(skimage.data.chelsea(), (112, 112))
    frames = np.stack([frame, np.ascontiguousarray(frame[:, ::-1])])  # ... and in the right half
    g, k = lite0(frames), grid(frames)
    rel = lambda f: np.linalg.norm(f[0] - f[1]) / np.linalg.norm(f[0])  # noqa: E731
    assert rel(k) > 3 * rel(g), (rel(g), rel(k))  # measured 0.31 and 1.29
    assert np.allclose(k.reshape(2, FEATURE_DIM, 9).mean(-1), g, atol=0.35 * np.abs(g).max())


def test_padding_feature_is_the_mean_frame_feature(lite0: FeatureExtractor) -> None:
    mean_frame = np.broadcast_to(IMAGENET_MEAN_RGB, (1, 50, 60, 3)).copy()
    assert np.allclose(lite0(mean_frame)[0], lite0.padding_feature, atol=1e-5)
    assert lite0.padding_feature.any()
    frames = np.random.default_rng(1).integers(0, 256, (4, 32, 32, 3), dtype=np.uint8)
    mask = np.array([True, True, False, False])
    f = lite0.clip_features(frames, mask)
    assert np.allclose(f[:2], lite0(frames[:2]), atol=1e-5)
    assert np.array_equal(f[2], lite0.padding_feature) and np.array_equal(f[3], lite0.padding_feature)


@pytest.mark.parametrize(
    "bad",
    [np.zeros((3, 32, 32), np.uint8), np.zeros((2, 32, 32, 3), np.float32), np.zeros((0, 32, 32, 3), np.uint8), [1, 2]],
)
def test_bad_frames_raise_clear_errors(lite0: FeatureExtractor, bad) -> None:
    with pytest.raises(ValueError, match="frames must"):
        lite0(bad)


def test_unknown_extractor() -> None:
    with pytest.raises(ValueError, match="unknown extractor"):
        FeatureExtractor("resnet50")


def make_frames_dataset(
    root, clips: int = 3, frames_per_clip: int = 5, size: tuple[int, int] = (48, 64)
) -> list[Annotation]:
    """A tiny IIT-V2C-layout dataset: one frames folder per video, one clip per video."""
    rng = np.random.default_rng(0)
    commands = [
        "righthand take cup",
        "lefthand open fridge",
        "bothhand carry pan",
        "garbage",
        "righthand pour milk to cup",
    ]
    recs = []
    for i in range(clips):
        vid = root / "videos" / f"P01_cam01_P01_task{i}"
        vid.mkdir(parents=True)
        base = rng.integers(0, 256, (*size, 3), dtype=np.uint8)
        for j in range(frames_per_clip + 2):
            cv2.imwrite(str(vid / f"{j:06d}.png"), np.roll(base, 3 * j, axis=1))
        recs.append(Annotation(f"P01_cam01_P01_task{i}_1", 1, frames_per_clip, commands[i % len(commands)]))
    write_annotations(root / "train.txt", recs)
    return recs


def test_cache_split_writes_then_reuses_the_cache(tmp_path, monkeypatch, lite0: FeatureExtractor) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    recs = make_frames_dataset(tmp_path / "ds")
    fs = cache_split(tmp_path / "ds", "train", lite0, n_frames=8, progress=False)
    assert fs.clip_ids == [r.clip_id for r in recs] and fs.commands == [r.command for r in recs]
    assert fs.features.shape == (3, 8, FEATURE_DIM) and fs.masks.sum(1).tolist() == [5, 5, 5]
    assert fs.lengths.tolist() == [r.num_frames for r in recs] == [5, 5, 5]  # frames before sampling
    assert fs.features.dtype == np.float16  # the cache's values, at half the memory of float32
    folder = cache_dir("efficientnet-lite0", tmp_path / "ds", "train", 8)
    assert folder.is_relative_to(tmp_path / "cache" / "features" / "efficientnet-lite0")
    assert sorted(p.name for p in folder.iterdir()) == sorted(f"{r.clip_id}.npz" for r in recs)

    calls = []
    monkeypatch.setattr(lite0, "maps", lambda *a: calls.append(1) or pytest.fail("cache not used"))
    again = cache_split(tmp_path / "ds", "train", lite0, n_frames=8, progress=False)
    assert not calls and np.array_equal(again.features, fs.features) and np.array_equal(again.masks, fs.masks)
    monkeypatch.undo()
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    # a different n is a different cache; a changed video invalidates its clip
    assert cache_split(tmp_path / "ds", "train", lite0, n_frames=4, progress=False).features.shape == (
        3,
        4,
        FEATURE_DIM,
    )
    frame = tmp_path / "ds" / "videos" / "P01_cam01_P01_task0" / "000002.png"
    cv2.imwrite(str(frame), np.zeros((48, 64, 3), np.uint8))
    os.utime(frame, ns=(frame.stat().st_atime_ns, frame.stat().st_mtime_ns + 10**9))  # coarse-mtime file systems
    changed = cache_split(tmp_path / "ds", "train", lite0, n_frames=8, progress=False)
    assert not np.allclose(changed.features[0], fs.features[0]) and np.array_equal(changed.features[1], fs.features[1])
    # features computed by another runtime are computed again (they differ in the last bits)
    passes = []
    pt = FeatureExtractor("efficientnet-lite0", batch_size=4, net=lite0.net, runtime="torch")
    assert pt.padding_feature.shape == (FEATURE_DIM,)  # computed before counting
    forward = pt.maps
    monkeypatch.setattr(pt, "maps", lambda f: passes.append(len(f)) or forward(f))
    by_torch = cache_split(tmp_path / "ds", "train", pt, n_frames=8, progress=False)
    assert passes == [5, 5, 5]
    np.testing.assert_allclose(by_torch.features, changed.features, rtol=2e-3, atol=2e-3)


def test_extractors_of_one_backbone_share_one_forward_pass(tmp_path, monkeypatch, lite0: FeatureExtractor) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    make_frames_dataset(tmp_path / "ds")
    grid_alone = FeatureExtractor("efficientnet-lite0-grid3")
    alone = [cache_split(tmp_path / "ds", "train", e, n_frames=8, progress=False) for e in (grid_alone, lite0)]
    exts = extractors(["efficientnet-lite0-grid3", "efficientnet-lite0", "efficientnet-lite0-grid3"])
    assert [e.name for e in exts] == ["efficientnet-lite0-grid3", "efficientnet-lite0"]
    assert exts[0].net is exts[1].net and exts[0].shares_maps_with(exts[1])
    for e in exts:
        assert e.padding_feature.shape == (e.dim,)  # computed once per extractor, before counting
    passes = []
    forward = exts[0].maps
    monkeypatch.setattr(exts[0], "maps", lambda f: passes.append(len(f)) or forward(f))
    monkeypatch.setattr(exts[1], "maps", lambda f: pytest.fail("second forward pass"))
    grid, glob = cache_splits(tmp_path / "ds", "train", exts, n_frames=8, force=True, progress=False)
    assert passes == [5, 5, 5]  # real frames only, once per clip for both extractors
    assert grid.features.shape == (3, 8, 9 * FEATURE_DIM) and glob.features.shape == (3, 8, FEATURE_DIM)
    # the same values as each extractor on its own network (float16 cache: up to one rounding step)
    np.testing.assert_allclose(grid.features, alone[0].features, rtol=2e-3, atol=2e-3)
    np.testing.assert_allclose(glob.features, alone[1].features, rtol=2e-3, atol=2e-3)
    assert np.array_equal(grid.masks, glob.masks)
    with pytest.raises(ValueError, match="unknown extractor"):
        extractors(["efficientnet-lite0", "vgg16"])


def test_v2c_features_cli(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    make_frames_dataset(tmp_path / "ds", clips=2)
    assert main([str(tmp_path / "ds"), "--n-frames", "4", "--threads", "2"]) == 0
    assert "efficientnet-lite0 train: 2 clips" in capsys.readouterr().out
    assert main([str(tmp_path / "missing")]) == 2
    assert "no such dataset folder" in capsys.readouterr().err


def reaching_arm(n: int = 8) -> np.ndarray:
    """``(n, 240, 320, 3)`` frames: a textured table scene, a bright arm reaching down to the right."""
    rng = np.random.default_rng(1)
    scene = rng.integers(40, 160, (240, 320, 3), dtype=np.uint8)
    frames = np.repeat(scene[None], n, axis=0)
    for i, f in enumerate(frames):
        x, y = 90 + 10 * i, 70 + 10 * i
        f[: y + 1, x - 8 : x + 9] = (235, 200, 170)
    return frames


def test_the_hand_extractor_adds_the_hand_window_as_a_last_cell_that_sees_only_the_window(
    lite0: FeatureExtractor,
) -> None:
    hand = FeatureExtractor("efficientnet-lite0-grid3-hand", batch_size=4, net=lite0.net)
    grid = FeatureExtractor("efficientnet-lite0-grid3", batch_size=4, net=lite0.net)
    assert EXTRACTORS["efficientnet-lite0-grid3-hand"].cells == 10 and hand.dim == 10 * FEATURE_DIM
    assert hand.shares_maps_with(grid) and hand.padding_feature.shape == (hand.dim,)
    frames = reaching_arm()
    f = hand(frames)
    cells = f.reshape(len(frames), FEATURE_DIM, 10)  # channel-major, the hand window last
    np.testing.assert_allclose(cells[:, :, :9].reshape(len(frames), -1), grid(frames), atol=1e-4)
    boxes = hand_boxes(frames)
    assert np.array_equal(hand(frames, boxes), f)
    # change the scene where the last window is not: the grid sees it, the last hand cell does not
    x0 = boxes[-1][0]
    changed = frames.copy()
    changed[:, :, : max(0, x0 - 1)] = 255 - changed[:, :, : max(0, x0 - 1)]  # same in every frame: no motion
    assert np.array_equal(hand_boxes(changed), boxes) and x0 > 60
    g = hand(changed).reshape(len(frames), FEATURE_DIM, 10)
    np.testing.assert_allclose(g[-1, :, 9], cells[-1, :, 9], atol=1e-5)
    assert np.abs(g[-1, :, :9] - cells[-1, :, :9]).max() > 0.1
    # and the window does matter: the same frames cropped elsewhere give another hand cell
    elsewhere = boxes.copy()
    elsewhere[:, :2] = 0
    assert np.abs(hand(frames, elsewhere).reshape(len(frames), FEATURE_DIM, 10)[-1, :, 9] - cells[-1, :, 9]).max() > 0.1


def test_a_feature_stream_follows_the_hand_across_batches_and_starts_over_on_reset(lite0: FeatureExtractor) -> None:
    hand = FeatureExtractor("efficientnet-lite0-grid3-hand", batch_size=4, net=lite0.net)
    frames = reaching_arm()
    stream = FeatureStream(hand)
    pieces = np.concatenate([stream(frames[:3]), stream(frames[3:4]), stream(frames[4:])])
    np.testing.assert_allclose(pieces, hand(frames), atol=1e-5)
    assert np.abs(stream(frames[5:]) - hand(frames[5:])).max() > 0.1  # not reset: the windows carry on
    stream.reset()
    np.testing.assert_allclose(stream(frames[5:]), hand(frames[5:]), atol=1e-5)  # a new clip from frame 5
    plain = FeatureStream(lite0)
    np.testing.assert_allclose(plain(frames[:2]), lite0(frames[:2]), atol=1e-6)


def test_the_cache_tracks_the_hand_over_every_frame_and_shards_fill_one_cache(
    tmp_path, monkeypatch, lite0: FeatureExtractor
) -> None:
    monkeypatch.setenv("V2C_DATA", str(tmp_path / "cache"))
    make_frames_dataset(tmp_path / "ds", clips=3, frames_per_clip=9)
    hand = FeatureExtractor("efficientnet-lite0-grid3-hand", batch_size=4, net=lite0.net)
    first = cache_splits(tmp_path / "ds", "train", [hand], n_frames=4, progress=False, shards=(0, 2))[0]
    assert first.masks[0].all() and not first.masks[1].any()  # clip 1 is the other shard's
    second = cache_splits(tmp_path / "ds", "train", [hand], n_frames=4, progress=False, shards=(1, 2))[0]
    assert second.masks.all()  # clips 0 and 2 from the cache, clip 1 computed
    ds = IITV2CDataset(tmp_path / "ds", "train", n_frames=4)
    raw = ds.clip_frames(1)
    picked = sample_uniform(len(raw), 4)
    frames, mask = pad_with_mean_frame(raw[picked], 4)
    expected = hand.clip_features(frames, mask, hand_boxes(raw)[picked])
    np.testing.assert_allclose(second.features[1], expected, rtol=2e-3, atol=2e-3)
    with pytest.raises(ValueError, match="shard"):
        cache_splits(tmp_path / "ds", "train", [hand], n_frames=4, progress=False, shards=(2, 2))
    assert main([str(tmp_path / "ds"), "--shard", "x"]) == 2
