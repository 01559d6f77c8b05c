"""``v2c-eval primitives`` end to end on one physical episode: the scene built from its seed, the
executor acting on what the head camera saw, the simulator's judgement, the table and the JSON."""

from __future__ import annotations

import json
from pathlib import Path

from v2c_executor.evaluate import main


def test_one_reach_episode_is_judged_tabled_and_written(tmp_path: Path) -> None:
    """Seed 2001: the right hand reaches a cup near the body's middle (x 0.43 m, y -0.05 m), which
    it stopped 11 cm short of while the wrist's flexion range was ±1.0 rad."""
    js, md = tmp_path / "episodes.json", tmp_path / "table.md"
    args = ["primitives", "--scenes", "1", "--seed", "2001", "--verbs", "reach", "--hands", "righthand"]
    assert main([*args, "--json", str(js), "--markdown", str(md)]) == 0
    (ep,) = json.loads(js.read_text())
    assert (ep["verb"], ep["hand"], ep["seed"], ep["commands"]) == ("reach", "righthand", 2001, ["righthand reach cup"])
    assert ep["sim_time"] > 1.0 and ep["tilt_deg"] < 5.0 and ep["slip_m"] < 0.01
    assert ep["result"] == "ok", ep["reason"]
    # judged by the simulator: the hand at a grasp frame of the object
    assert ep["judge"]["grasp_distance"] <= 0.03 and ep["success"]
    table = md.read_text()
    assert "seeds 2001..2001" in table and "in progress" not in table
    assert "| reach | righthand | 1 | 1 |" in table
    assert main(["primitives", "--verbs", "fly"]) == 2
    assert main(["primitives", "--verbs", "stir", "--hands", "bothhand"]) == 2  # a one-hand verb


def test_a_command_refused_as_it_is_submitted_fails_the_episode_with_its_reason() -> None:
    """Seed 4012, stir with the right hand: the pan stands 1.00 m from the right shoulder, so
    ``stir pan`` is refused when submitted, while ``take spoon`` runs. The episode counted as the
    take's "ok" before (its tip never in the pan); it is now refused, with the reason."""
    from v2c_executor.evaluate import run_episode

    ep = run_episode("stir", "righthand", 4012, 60.0)
    assert ep.commands == ["righthand take spoon", "righthand stir pan"]
    assert ep.result == "refused" and "unreachable" in ep.reason and not ep.success


def test_a_pour_with_the_arm_far_out_keeps_the_robot_on_its_feet() -> None:
    """Seed 4046, right hand: a cup taken and poured into the pan, the arm reaching far out. While
    the fingers squeezed the held cup against the grasp constraint, the soles' centre of pressure
    sat 11 cm behind the centre of mass; the hand stopped 8.7 cm short over the pan (given 70 % of
    their effort, the arm's servos held it up, the centre of pressure reached the heels in the
    tilt and the robot fell over backwards). Holding the fingers where they touched the cup, it
    pours all of it."""
    from v2c_executor.evaluate import run_episode

    ep = run_episode("pour", "righthand", 4046, 30.0)
    assert ep.commands == ["righthand take cup", "righthand pour cup to pan"]
    assert ep.result == "ok", ep.reason
    assert ep.stable and ep.tilt_deg < 5.0 and ep.slip_m < 0.01
    assert ep.judge["particles_in_target"] >= 0.6 and ep.success
