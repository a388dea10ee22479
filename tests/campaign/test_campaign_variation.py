"""A run's concrete scene comes from (campaign seed, run index) alone."""

from __future__ import annotations

from app.campaign.spec import Campaign
from app.campaign.variation import derive
from app.sim import load_scene
from tests.campaign.conftest import small_campaign


def _campaign(**change) -> Campaign:
    doc = small_campaign()
    doc["vary"].update({"miss_probability": {"uniform": [0, 0.1]},
                        "false_detection_rate": {"uniform": [0, 0.5]},
                        "slip_probability": {"uniform": [0, 0.1]},
                        "faults": [{"service": "camera", "method": "capture",
                                    "error_probability": {"uniform": [0, 0.1]}}]})
    doc["vary"]["parts"][0]["margin"] = {"uniform": [0.005, 0.02]}
    doc["vary"]["parts"][0]["leaning"] = {"int": [0, 1]}
    doc.update(change)
    return Campaign.model_validate(doc)


def test_the_same_seed_and_index_give_the_same_scene_in_any_order():
    c, base = _campaign(), load_scene("bin_parts")
    forward = [derive(c, base, i) for i in range(6)]
    backward = [derive(c, base, i) for i in reversed(range(6))][::-1]
    for a, b in zip(forward, backward, strict=True):
        assert a.scene == b.scene and a.values == b.values and a.seed == b.seed
    assert len({v.seed for v in forward}) == 6
    assert len({tuple(sorted(v.values.items())) for v in forward}) == 6
    other = derive(_campaign(seed=6), base, 0)
    assert other.values != forward[0].values


def test_the_values_land_in_the_scene():
    c, base = _campaign(), load_scene("bin_parts")
    for i in range(20):
        v = derive(c, base, i)
        s, val = v.scene, v.values
        spawn = s.spawns[0]
        n = sum(x.count for x in spawn.objects)
        assert n == val["parts.0"] and 2 <= n <= 3
        assert n == val["parts.0.part_a"] + val["parts.0.part_b"]
        assert spawn.leaning == val["leaning.0"] <= n
        assert spawn.margin == val["margin.0"]
        assert s.pose_noise.position == val["pose_noise_position"] <= 0.002
        assert s.pose_noise.angle == base.pose_noise.angle  # not varied: the base scene's
        assert s.miss_probability == val["miss_probability"]
        assert s.false_detection_rate == val["false_detection_rate"]
        assert s.slip_probability == val["slip_probability"]
        assert s.robot_speed == val["robot_speed"] in (0.5, 1.0)
        assert s.faults[0].error_probability == val["fault.camera.capture.error"]
        assert s.seed == v.seed and s.name == f"small-run-{i}"


def test_the_concrete_scene_is_a_scene_file(tmp_path):
    import yaml

    from app.campaign.variation import scene_document

    c, base = _campaign(), load_scene("bin_parts")
    v = derive(c, base, 3)
    f = tmp_path / "run-3.yaml"
    f.write_text(yaml.safe_dump(scene_document(v.scene)))
    again = load_scene(f)
    assert again.model_dump(exclude={"source"}) == v.scene.model_dump(exclude={"source"})
