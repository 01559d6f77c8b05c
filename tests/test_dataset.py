"""SIM-V2C generation: plan (frequencies, minimal pairs, splits), label audit, determinism, resume,
the loader on a generated corpus, and the v2c-dataset CLI. Real PyBullet and Pinocchio throughout."""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from robot_description import catalog as C
from v2c_common.annotations import read_annotations
from v2c_common.language import parse
from v2c_translator.dataset.catalog import (
    CATALOG,
    CONTENT_CARRIER,
    HANDLING,
    SHOWN_VERBS,
    TASK_BY_TEXT,
    TASKS,
    stage_parts,
)
from v2c_translator.dataset.cli import main as cli_main
from v2c_translator.dataset.generate import (
    PRESETS,
    SPLITS,
    ClipSimulator,
    GeneratorConfig,
    PlacedObject,
    VideoPlan,
    build_scene,
    corpus_lock,
    generate_corpus,
    iter_clip_meta,
    plan_corpus,
)
from v2c_translator.dataset.loader import IITV2CDataset

SMALL = replace(PRESETS["standard"], clips=12, clips_per_video=6, width=160, height=120, idle_s=(0.1, 0.3))
"""A 12-clip corpus in two videos, at 160x120 to keep the test short (the corpus default is 320x240)."""


def test_every_task_is_a_command_of_the_language() -> None:
    assert len(TASKS) == len(TASK_BY_TEXT)
    for task in TASKS:
        c = parse(task.text)
        assert c.actionable and c.verb in SHOWN_VERBS
        if c.verb in ("pour", "transfer"):
            assert c.target and task.target == c.target_name


def test_objects_are_robot_description_models() -> None:
    """One object catalog: every SIM-V2C object is a robot_description model, turned to face the
    demonstrator; the robot world's objects are the same models, not copies."""
    for name, obj in CATALOG.items():
        spec = C.OBJECTS[name]
        assert obj.parts == stage_parts(C.model_parts(name), HANDLING[name].yaw)
        assert obj.mass == spec.mass and obj.height == pytest.approx(spec.size[2], abs=1e-4)
        assert spec.name in spec.command_names
        if name in ("cup", "bowl", "pan", "plate"):  # pour, stir and transfer targets
            assert 0 < obj.inner_radius < spec.opening
    assert {"cup", "bowl", "pan", "plate", "milk box", "bottle", "knife", "kettle", "egg"} <= set(C.CATALOG)
    assert C.OBJECTS["cereal box"].urdf is None  # shown by demonstrations only
    for content, carrier in CONTENT_CARRIER.items():  # the robot's words mean what the demonstrations show
        assert content in (*C.OBJECTS[carrier].command_names, *C.OBJECTS[carrier].contents), content
    pan, kettle = CATALOG["pan"], CATALOG["kettle"]
    assert pan.grasp[1] > pan.side and kettle.grasp[1] > 0 > kettle.mouth[1]  # handles toward the demonstrator
    assert len(pan.circles) == 2 and pan.radius > pan.circles[0][2]  # the handle has its own footprint


def test_default_plan_follows_iit_v2c(iit_v2c_dev: Path) -> None:
    config = GeneratorConfig()
    plans = plan_corpus(config, seed=0, annotation_path=iit_v2c_dev)
    commands = [c for p in plans for c in p.commands]
    assert len(commands) == config.clips == 5400
    counts = Counter(commands)
    assert len(counts) >= 60
    verbs = Counter(TASK_BY_TEXT[c].command.verb for c in commands)
    assert set(verbs) == set(SHOWN_VERBS)
    assert verbs.most_common(1)[0][0] == "carry"  # IIT-V2C's most frequent verb
    real = Counter(a.command for a in read_annotations(iit_v2c_dev))
    # the real data's most common showable command is among ours' most common
    top_real = max((c for c in counts), key=lambda c: real.get(c, 0))
    assert counts[top_real] >= sorted(counts.values())[-20]
    # splits by scene: each video is in one split, the shares are near the config's
    shares = Counter(p.split for p in plans)
    assert set(shares) == set(SPLITS)
    assert abs(shares["test"] / len(plans) - config.test_fraction) < 0.05
    assert len({p.video_id for p in plans}) == len(plans)


def test_minimal_pairs_share_scenes(iit_v2c_dev: Path) -> None:
    plans = plan_corpus(GeneratorConfig(clips=600), seed=3, annotation_path=iit_v2c_dev)
    found = Counter()
    for p in plans:
        cmds = set(p.commands)
        for text in cmds:
            c = parse(text)
            if c.verb == "take" and {f"{c.hand} reach {c.object_name}", f"{c.hand} carry {c.object_name}"} <= cmds:
                found["reach/take/carry"] += 1
            if c.hand == "righthand" and " ".join(("lefthand", *c.words[1:])) in cmds:
                found["left/right"] += 1
            if c.verb == "pour" and any(parse(o).verb == "transfer" and parse(o).target == c.target for o in cmds):
                found["pour/transfer"] += 1
    assert found["reach/take/carry"] >= 10 and found["left/right"] >= 10 and found["pour/transfer"] >= 2, found


def test_scenes_differ_by_seed_and_are_reproducible(iit_v2c_dev: Path) -> None:
    a = [build_scene(p, SMALL) for p in plan_corpus(SMALL, 11, iit_v2c_dev)]
    again = [build_scene(p, SMALL) for p in plan_corpus(SMALL, 11, iit_v2c_dev)]
    other = [build_scene(p, SMALL) for p in plan_corpus(SMALL, 12, iit_v2c_dev)]
    assert a == again
    assert all(x.objects != y.objects and x.camera != y.camera for x, y in zip(a, other, strict=False))
    for scene in a:
        assert 2 <= sum(o.distractor for o in scene.objects) <= 6
        yaw = math.degrees(math.atan2(-scene.camera.eye[0], scene.camera.target[1] - scene.camera.eye[1]))
        assert abs(yaw) <= 15.0 + 1e-6


def test_audit_fails_a_clip_the_simulator_cannot_show(iit_v2c_dev: Path) -> None:
    """An object out of the demonstrator's reach: take and reach clips fail their audit, naming why."""
    plan = VideoPlan(0, "S00000_cam01_S00000_take", 5, "train", ("righthand take cup", "righthand reach cup"))
    scene = build_scene(plan, SMALL)
    far = tuple(replace(o, xy=(-0.55, -0.25)) if o.name == "cup" else o for o in scene.objects)
    sim = ClipSimulator(replace(scene, objects=far), SMALL)
    take = sim.run(TASK_BY_TEXT["righthand take cup"], 1)
    assert not take.ok and not take.audit["checks"]["held_by_named_hand"] and not take.audit["checks"]["off_table"]
    reach = sim.run(TASK_BY_TEXT["righthand reach cup"], 1)
    assert not reach.ok and reach.audit["values"]["hand_to_object"] > 0.05
    near = ClipSimulator(scene, SMALL).run(TASK_BY_TEXT["righthand take cup"], 1)
    assert near.ok, near.audit
    assert near.audit["values"]["moved_right"] > 2 * near.audit["values"]["moved_left"]
    assert isinstance(scene.objects[0], PlacedObject)


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generate_twice_identical_and_resume(tmp_path: Path, iit_v2c_dev: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    summary = generate_corpus(SMALL, 7, a, workers=2, annotation_path=iit_v2c_dev)
    generate_corpus(SMALL, 7, b, workers=2, annotation_path=iit_v2c_dev)
    files_a = _files(a)
    assert files_a == _files(b)
    assert sum(summary["clips"].values()) == 12  # given-up commands are replaced
    assert {"train.txt", "val.txt", "test.txt", "generation.json"} <= set(files_a)
    videos = sorted((a / "videos").glob("*.avi"))
    assert len(videos) == 2
    # resume: a video lost in an interruption is rendered again, identically; the other is kept
    lost = videos[1].stem
    (b / "videos" / f"{lost}.avi").unlink()
    (b / "meta" / f"{lost}.video.json").unlink()
    kept = (b / "videos" / f"{videos[0].stem}.avi").stat().st_mtime_ns
    (b / "videos" / f"{lost}.partial-4242.avi").write_bytes(b"cut short")  # what a stopped run leaves
    (b / "meta" / f"{lost}_1.json.4242.tmp").write_text("{")
    with corpus_lock(b), pytest.raises(RuntimeError, match="another v2c-dataset generate is writing"):
        generate_corpus(SMALL, 7, b, workers=1, annotation_path=iit_v2c_dev)  # one generator at a time
    generate_corpus(SMALL, 7, b, workers=1, annotation_path=iit_v2c_dev)
    assert _files(b) == files_a  # the half-written files are gone
    assert (b / "videos" / f"{videos[0].stem}.avi").stat().st_mtime_ns == kept
    with pytest.raises(ValueError, match="other settings"):
        generate_corpus(SMALL, 8, b, annotation_path=iit_v2c_dev)

    # growth: the 6-clip corpus is the 12-clip one's first video, rendered identically; given the
    # second video (as a resumed run would be), growing it to 12 clips gives the 12-clip files
    c = tmp_path / "c"
    generate_corpus(replace(SMALL, clips=6), 7, c, annotation_path=iit_v2c_dev)
    assert sorted(p.stem for p in (c / "videos").glob("*.avi")) == [videos[0].stem]
    assert all(files_a[k] == v for k, v in _files(c).items() if k.startswith(("videos/", "meta/")))
    for k, v in files_a.items():
        if k.startswith(("videos/", "meta/")) and videos[1].stem in k:
            (c / k).write_bytes(v)
    generate_corpus(SMALL, 7, c, annotation_path=iit_v2c_dev)
    assert _files(c) == files_a
    with pytest.raises(ValueError, match="grow, not shrink"):
        generate_corpus(replace(SMALL, clips=6), 7, c, annotation_path=iit_v2c_dev)
    cut = tmp_path / "cut"  # 4 clips end in a video cut short: not a prefix of the 12-clip corpus
    cut.mkdir()
    settings = {"format": "sim-v2c/1", "seed": 7, "config": asdict(replace(SMALL, clips=4))}
    (cut / "settings.json").write_text(json.dumps(settings, sort_keys=True) + "\n")
    with pytest.raises(ValueError, match="cut short"):
        generate_corpus(SMALL, 7, cut, annotation_path=iit_v2c_dev)

    # the loader reads it; metadata and audit are there for every clip
    records = {s: read_annotations(a / f"{s}.txt") for s in SPLITS}
    split_of_video = {}
    for split, recs in records.items():
        for r in recs:
            assert split_of_video.setdefault(r.video_id, split) == split  # no scene in two splits
    train = IITV2CDataset(a, "train")
    sample = train[0]
    assert sample.frames.shape == (30, 120, 160, 3) and sample.mask.sum() >= 10
    assert sample.frames[sample.mask].std() > 5  # real rendered pixels, not padding
    metas = list(iter_clip_meta(a))
    assert len(metas) == sum(len(r) for r in records.values())
    for m in metas:
        assert m["audit"]["ok"] and m["command"] == next(
            r.command for rs in records.values() for r in rs if r.clip_id == m["clip_id"]
        )
        assert (
            m["scene_seed"]
            and m["clip_seed"]
            and m["objects"]
            and len(m["hand_trajectories"]["right"]) == m["rendered_frames"]
        )
        actor = [o for o in m["objects"] if o["role"] == "actor"]
        assert actor and len(actor[0]["final_pose"]) == 7

    # CLI: stats (printed and JSON) and contact sheets
    out = tmp_path / "stats.json"
    assert cli_main(["stats", str(a), "--json", str(out)]) == 0
    stats = json.loads(out.read_text())
    assert stats["clips_total"] == len(metas) and stats["distinct_commands"] >= 5 and stats["vocabulary_size"] >= 5
    assert cli_main(["sheet", str(a), "--out-dir", str(tmp_path / "sheets"), "--hands"]) == 0
    import cv2

    sheet = cv2.imread(str(tmp_path / "sheets" / "sheet_train.png"))
    assert sheet is not None and sheet.shape[0] > 120 and np.std(sheet) > 10
    hands = cv2.imread(str(tmp_path / "sheets" / "hands_train.png"))  # frame + 4 hand windows per clip
    assert hands is not None and hands.shape[1] == 2 * (160 + 4 * 122 + 10) + 4 and np.std(hands) > 10


def test_test_only_corpus_keeps_the_scenes_and_puts_them_all_in_test(
    iit_v2c_dev: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--val-fraction 0 --test-fraction 1`` (a corpus only scored, like the ``hard`` test corpus):
    the same videos and commands as the preset's plan, every one in test."""
    hard = replace(PRESETS["hard"], clips=300)
    plans = plan_corpus(hard, seed=1, annotation_path=iit_v2c_dev)
    test_only = plan_corpus(replace(hard, val_fraction=0.0, test_fraction=1.0), seed=1, annotation_path=iit_v2c_dev)
    assert Counter(p.split for p in plans)["test"] < len(plans) / 2
    assert {p.split for p in test_only} == {"test"}
    assert [(p.video_id, p.commands) for p in test_only] == [(p.video_id, p.commands) for p in plans]
    with pytest.raises(ValueError, match="at most 1"):
        replace(hard, val_fraction=0.2, test_fraction=0.9)
    argv = ["generate", "--clips", "6", "--out", str(tmp_path / "c"), "--val-fraction", "0.5", "--test-fraction", "0.6"]
    assert cli_main(argv) == 1
    assert "at most 1" in capsys.readouterr().err and not (tmp_path / "c").exists()


def test_cli_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["stats", str(tmp_path)]) == 1
    assert "no train.txt" in capsys.readouterr().err
    (tmp_path / "train.txt").write_text("S1_cam01_S1_x_1\n0 10\nrighthand take cup\n\n")
    assert cli_main(["sheet", str(tmp_path)]) == 1
    assert "S1_cam01_S1_x_1" in capsys.readouterr().err


def test_presets_order_difficulty(iit_v2c_dev: Path) -> None:
    def spread(name: str) -> tuple[float, float, float]:
        config = replace(PRESETS[name], clips=240)
        scenes = [build_scene(p, config) for p in plan_corpus(config, 4, iit_v2c_dev)]
        yaws = [abs(math.atan2(-s.camera.eye[0], s.camera.target[1] - s.camera.eye[1])) for s in scenes]
        distractors = [sum(o.distractor for o in s.objects) for s in scenes]
        girth = [s.proportions.girth for s in scenes]
        return max(yaws), float(np.mean(distractors)), float(np.ptp(girth))

    easy, standard, hard = (spread(n) for n in ("easy", "standard", "hard"))
    assert easy[0] < standard[0] < hard[0]
    assert easy[1] < standard[1] < hard[1]
    assert easy[2] < standard[2] < hard[2]
    assert math.degrees(standard[0]) > 10  # the ±15° yaw range is used


def test_standard_body_proportions_span_30_percent(iit_v2c_dev: Path) -> None:
    config = replace(PRESETS["standard"], clips=240)
    body = [build_scene(p, config).proportions for p in plan_corpus(config, 5, iit_v2c_dev)]
    girth = [b.girth for b in body]
    assert min(girth) < 0.78 and max(girth) > 1.22 and min(girth) >= 0.7 and max(girth) <= 1.3
    for b in body:  # lengths within the adult range the IK reaches the table with
        assert 0.9 <= b.height <= 1.1 and 0.9 <= b.arm <= 1.1
        assert b.shoulder == pytest.approx(1 + (b.girth - 1) / 2, abs=1e-4)


def test_push_clip_audit_is_json(iit_v2c_dev: Path) -> None:
    plan = VideoPlan(0, "S00000_cam01_S00000_push", 9, "train", ("righthand push cup",))
    result = ClipSimulator(build_scene(plan, SMALL), SMALL).run(TASK_BY_TEXT["righthand push cup"], 2)
    assert result.ok, result.audit
    assert json.loads(json.dumps(result.audit)) == result.audit
    assert result.audit["values"]["pushed"] >= 0.06


def test_config_from_settings_round_trips_and_knows_the_old_camera() -> None:
    """A corpus's settings.json (also kept in a trained model's config) gives back its config;
    settings written before the camera knobs existed get that camera (52°, upper body)."""
    from v2c_translator.dataset.generate import config_from_settings

    for name, config in PRESETS.items():
        settings = json.loads(json.dumps({"format": "sim-v2c/1", "seed": 3, "config": asdict(config)}))
        assert config_from_settings(settings) == config, name
    old = {"format": "sim-v2c/1", "seed": 0, "config": asdict(PRESETS["standard"])}
    del old["config"]["camera_fov_deg"], old["config"]["camera_look_at"]
    legacy = config_from_settings(old)
    assert (legacy.camera_fov_deg, legacy.camera_look_at) == (52.0, (0.0, 0.14, 1.1))
    with pytest.raises(ValueError, match="unknown generator settings"):
        config_from_settings({"format": "sim-v2c/1", "config": {"zoom": 2}})
    with pytest.raises(ValueError, match="not SIM-V2C"):
        config_from_settings({"config": {}})
