"""Campaign files: every problem is reported naming the field it is in."""

from __future__ import annotations

import pytest
import yaml

from app.campaign.engine import prepare
from app.campaign.spec import Campaign, CampaignError, Dist, campaign_from_data, load_campaign
from tests.campaign.conftest import small_campaign


def _error(data: dict) -> str:
    with pytest.raises(CampaignError) as e:
        campaign_from_data(data, "c.yaml")
    return str(e.value)


@pytest.mark.parametrize("change, field", [
    ({"runs": 0}, "runs"),
    ({"seed": -1}, "seed"),
    ({"program": ""}, "program"),
    ({"unknown": 1}, "unknown"),
    ({"run": {"time_scale": -1}}, "run.time_scale"),
    ({"vary": {"pose_noise_position": {"uniform": [0.003, 0.001]}}}, "vary.pose_noise_position"),
    ({"vary": {"miss_probability": {"uniform": [0.0, 1.5]}}}, "vary.miss_probability"),
    ({"vary": {"robot_speed": {"fixed": 1, "uniform": [0.5, 1]}}}, "vary.robot_speed"),
    ({"vary": {"parts": [{"count": {"int": [5, 2]}}]}}, "vary.parts.0.count"),
    ({"vary": {"parts": [{"count": {"choice": [1, 2], "weights": [1]}}]}}, "vary.parts.0.count"),
    ({"vary": {"faults": [{"service": "camera", "error_probability": {"uniform": [0.5, 0.9]},
                           "timeout_probability": 0.3}]}}, "vary.faults.0"),
    ({"expect": {"min_success_rate": 2}}, "expect.min_success_rate"),
])
def test_a_bad_field_is_named(change, field):
    msg = _error({**small_campaign(), **change})
    assert msg.startswith("c.yaml: "), msg
    assert f" {field}" in msg, msg


def test_what_the_file_names_is_checked_against_the_program_and_scene(tmp_path):
    def problem(**change) -> str:
        c = Campaign.model_validate({**small_campaign(), **change})
        with pytest.raises(CampaignError) as e:
            prepare(c)
        return str(e.value)

    assert "program:" in problem(program="no_such_program")
    assert "cell: the program names cell 'ur5_bin'" in problem(cell="ur10_palletizing")
    assert "scene:" in problem(scene="no_such_scene")
    assert "scene:" in problem(scene="pallet_layers")  # does not serve ur5_bin
    msg = problem(vary={"parts": [{"spawn": 3}]})
    assert "vary.parts.0.spawn" in msg and "no spawn 3" in msg
    msg = problem(vary={"parts": [{"mix": {"part_z": 1}}]})
    assert "vary.parts.0.mix.part_z" in msg
    msg = problem(vary={"parts": [{"layers": 2}]})
    assert "vary.parts.0.layers" in msg and "`bin` spawn" in msg
    msg = problem(vary={"faults": [{"service": "conveyor", "error_probability": 0.1}]})
    assert "faults.0.service" in msg


def test_a_file_that_is_not_yaml_or_not_a_mapping_is_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(CampaignError, match="bad.yaml: not valid YAML"):
        load_campaign(bad)
    bad.write_text("- a list\n")
    with pytest.raises(CampaignError, match="must be a mapping"):
        load_campaign(bad)


def test_relative_paths_are_taken_from_the_campaign_file(tmp_path):
    import json
    import shutil

    from planner.cell import samples_dir

    shutil.copy(samples_dir() / "programs" / "bin_picking.json", tmp_path / "mine.json")
    scene = yaml.safe_load((samples_dir() / "scenes" / "bin_parts.yaml").read_text())
    (tmp_path / "s.json").write_text(json.dumps({**scene, "name": "s"}))
    f = tmp_path / "c.yaml"
    f.write_text(yaml.safe_dump(small_campaign(program="mine.json", scene="s.json")))
    plan = prepare(load_campaign(f))
    assert plan.program_path == tmp_path / "mine.json" and plan.scene.name == "s"


def test_distributions():
    import numpy as np

    assert Dist.model_validate(0.25).draw(np.random.default_rng(0)) == 0.25
    rng = np.random.default_rng(1)
    ints = {Dist.model_validate({"int": [2, 4]}).draw(rng) for _ in range(200)}
    assert ints == {2.0, 3.0, 4.0}
    w = Dist.model_validate({"choice": [1, 2], "weights": [0, 1]})
    assert {w.draw(rng) for _ in range(50)} == {2.0}
    u = [Dist.model_validate({"uniform": [0.1, 0.2]}).draw(rng) for _ in range(200)]
    assert 0.1 <= min(u) and max(u) <= 0.2 and max(u) - min(u) > 0.05
    with pytest.raises(ValueError, match="not true/false"):
        Dist.model_validate(True)


def test_every_shipped_campaign_loads_and_fits_its_program():
    from planner.cell import samples_dir

    files = sorted((samples_dir() / "campaigns").glob("*.yaml"))
    assert {f.stem for f in files} >= {"bin_picking", "mixed_case_palletizing",
                                       "multi_pick_depalletizing", "planning_failure_recovery",
                                       "dual_use_gripper", "motion_planning_stations"}
    for f in files:
        plan = prepare(load_campaign(f))
        assert plan.campaign.expect.statement, f"{f.name}: no stated expectation"
        assert plan.program_path.stem == f.stem


def test_a_shipped_campaign_takes_the_program_beside_it(tmp_path, monkeypatch):
    """A workspace holding its own copy of a sample program (as `kilobot serve` seeds it)
    does not make the shipped campaign's program name ambiguous."""
    import shutil

    from planner.cell import samples_dir

    ws = tmp_path / "ws"
    (ws / "programs").mkdir(parents=True)
    shutil.copy(samples_dir() / "programs" / "bin_picking.json", ws / "programs")
    monkeypatch.setenv("KILOBOT_WORKSPACE", str(ws))
    plan = prepare(load_campaign("bin_picking"))
    assert plan.program_path == samples_dir() / "programs" / "bin_picking.json"
