"""The orchestrator's plan (no process started) and the one table of exit codes."""

from __future__ import annotations

import re
import sys

import pytest
import yaml

from conftest import ROOT
from heli_bringup.orchestrate import RunOptions, plan
from heli_bringup.orchestrate.plan import COMPOSED
from heli_nodekit.exit_codes import Exit, markdown_table


def _p(spec, name: str) -> list[str]:
    """The values of ``-p name:=...`` in ``spec``'s argv."""
    argv = list(spec.argv)
    return [argv[i + 1].split(":=", 1)[1] for i, a in enumerate(argv[:-1])
            if a == "-p" and argv[i + 1].startswith(f"{name}:=")]


def test_the_plan_lists_the_processes_in_stop_order_with_their_roles(tmp_path):
    p = plan(RunOptions(record=str(tmp_path / "bag"), live=8766))
    assert [(c.name, c.role) for c in p.children] == [
        ("heli_sim", "plant"), ("heli_controller", "consumer"), ("heli_quantizer", "consumer"),
        ("heli_foxglove", "observer"), ("heli_recorder", "observer")]
    assert p.plant.name == "heli_sim" and p.elsewhere == ()
    sim = p.plant
    assert sim.argv[:3] == (sys.executable, "-m", "heli_sim.sim_node")
    assert _p(sim, "wait_for_subscribers") == ["2"] and _p(sim, "wait_for_recorder") == ["true"]  # the recorder counts
    assert all(_p(c, "expected_publishers") for c in p.children if c.role != "observer")
    assert p.role("observer")[1].grace > p.plant.grace  # the recorder drains before SIGKILL


def test_a_set_comes_after_the_plans_own_items_so_it_wins():
    p = plan(RunOptions(sets=["heli_sim.wait_for_subscribers=3", "heli_controller.k1=[12.0,12.0]"]))
    assert _p(p.plant, "wait_for_subscribers") == ["1", "3"]
    assert _p(p.role("consumer")[0], "k1") == ["[12.0, 12.0]"]


def test_a_refused_value_is_refused_by_the_plan_before_anything_starts(tmp_path):
    with pytest.raises(ValueError, match="unknown node"):
        plan(RunOptions(sets=["heli_simm.case=1"]))
    with pytest.raises(ValueError, match="no --lockstep"):
        plan(RunOptions(hardware=True, lockstep=True))
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x").write_text("")
    with pytest.raises(ValueError, match="not empty"):
        plan(RunOptions(record=str(tmp_path / "bag")))


def test_the_composed_plan_is_one_process_with_its_overrides_file_as_text(tmp_path):
    """The overrides file is part of the plan (path and text): the child writes it when it starts."""
    p = plan(RunOptions(composed=True, sets=["heli_controller.k1=[12.0,12.0]"]), scratch=tmp_path)
    (loop,) = p.role("plant")
    assert loop.name == COMPOSED and loop.nodes == ("heli_sim", "heli_controller", "heli_quantizer")
    ((path, text),) = loop.files
    assert path.parent == tmp_path and not path.exists()  # planned, not written
    assert str(path) == loop.argv[-1]
    doc = yaml.safe_load(text)
    assert doc["heli_controller"]["ros__parameters"]["k1"] == [12.0, 12.0]
    assert doc["heli_sim"]["ros__parameters"]["case"] == 2


def test_what_the_plant_waits_for_on_the_other_side_is_in_the_plan():
    """A split graph: the plant's extra items for a recorder on the other side are declared by the plan, and its
    argv is derived from them once the other side is known (nothing rewrites a planned argv)."""
    p = plan(RunOptions(lockstep=True, only=("heli_sim",)))
    sim = p.plant
    assert p.elsewhere == ("heli_controller", "heli_quantizer")
    assert sim.argv_for(set()) == list(sim.argv)
    with_recorder = sim.argv_for({"heli_controller", "heli_recorder"})
    assert with_recorder[:len(sim.argv)] == list(sim.argv)
    assert with_recorder[len(sim.argv):] == ["-p", "wait_for_subscribers:=2", "-p", "wait_for_recorder:=true"]
    assert plan(RunOptions(only=("heli_controller",))).plant is None  # the plant is over there


def test_exit_codes_have_one_meaning_each():
    assert len({e.value for e in Exit}) == len(Exit)
    assert all(e.meaning for e in Exit)
    assert {e for e in Exit if 10 <= e < 20} == {Exit.DIVERGED, Exit.TRIPPED, Exit.BOARD, Exit.LOOP_CRASH,
                                                  Exit.BAG_IO}  # the nodes' own: never the command's


def test_the_graph_pages_exit_code_table_is_the_modules():
    text = (ROOT / "docs" / "graph.md").read_text()
    m = re.search(r"<!-- exit-codes:[^>]*-->\n(.*?)\n<!-- /exit-codes -->", text, re.S)
    assert m, "docs/graph.md has no generated exit-code table"
    assert m.group(1) == markdown_table()


def test_the_status_line_says_the_drivers_state_as_the_stall_runner_reads_it():
    """The status line names the driver's lifecycle state; heli_bringup.stalls times its SIGSTOP from the armed
    time the line says (a stall runner that no longer recognised the line never stalled anything: a CI run
    skipped three stall tests and failed the fourth)."""
    from heli_bringup.orchestrate.monitor import Monitor
    from heli_bringup.stalls import armed_time

    monitor = Monitor.__new__(Monitor)  # its line, without its node
    driver = {"armed": "True", "lifecycle_state": "active", "sim_time": "6.25", "trip": "-", "stale_fraction": "0"}
    monitor.status = {"heli_driver": driver, "heli_controller": {}}
    line = monitor.line()
    assert line.startswith("armed (active)  t =    6.25 s") and armed_time(line) == 6.25, line
    monitor.status["heli_driver"] = {**driver, "armed": "False", "lifecycle_state": "inactive"}
    line = monitor.line()
    assert line.startswith("DISARMED (inactive)  t =") and armed_time(line) is None, line
