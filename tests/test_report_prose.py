"""The report's prose is computed: descriptions from the scenario's values, explanations from the summary."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from hil.analysis import explain
from hil.analysis.describe import describe
from plant.scenario import load_scenario

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results" / "summary.json"


@pytest.fixture(scope="module")
def paper_summary() -> dict:
    return json.loads(RESULTS.read_text())


def test_descriptions_come_from_the_road(tmp_path):
    assert describe(load_scenario("roll")) == (
        "left track: a 7.5 cm x 0.40 m rectangular bump met by the front axle at 0.50 s; "
        "right track: flat; 20.0 km/h for 5 s"
    )
    custom = tmp_path / "two.toml"
    custom.write_text(
        'name = "two"\ndescription = "whatever the author wrote"\nduration_s = 2.0\nspeed_kmh = 36.0\n'
        '[[bump]]\ntrack = "both"\nstart_m = 5.0\nlength_m = 0.5\nheight_m = 0.05\n'
        '[[bump]]\ntrack = "right"\nstart_m = 10.0\nlength_m = 1.0\nheight_m = -0.02\n'
    )
    text = describe(load_scenario(custom))
    assert "whatever" not in text
    assert text == (
        "left track: a 5.0 cm x 0.50 m rectangular bump met by the front axle at 0.50 s; "
        "right track: a 5.0 cm x 0.50 m rectangular bump met by the front axle at 0.50 s, then "
        "a -2.0 cm x 1.00 m rectangular bump met by the front axle at 1.00 s; 36.0 km/h for 2 s"
    )


def test_every_range_in_the_prose_follows_the_numbers(paper_summary):
    text = explain.explanations(paper_summary)
    heave = [paper_summary["scenarios"][n]["improvement_pct"]["heave"] for n in ("roll", "pitch", "combined")]
    assert f"heave {min(heave):.0f}-{max(heave):.0f} %" in text
    changed = copy.deepcopy(paper_summary)
    changed["scenarios"]["pitch"]["improvement_pct"]["heave"] = 42.0
    assert f"heave {min(heave):.0f}-42 %" in explain.explanations(changed)
    # a sign flip moves the metric from one paragraph to the other
    changed["scenarios"]["roll"]["improvement_pct"]["heave"] = -5.0
    agree, disagree = explain.directions(changed)
    assert "heave" not in agree and "heave -5 to 42 %" in disagree


def test_paper_prose_only_for_the_paper_tests(paper_summary):
    custom = {"scenarios": {"mine": copy.deepcopy(paper_summary["scenarios"]["roll"])}}
    del custom["scenarios"]["mine"]["paper"]
    del custom["scenarios"]["mine"]["sensitivity"]
    text = explain.explanations(custom)
    assert "paper's RMS values" not in text and "Table 1" not in text
    assert "No paper values** for mine" in text
    assert "Sensitivity variants" not in text  # none were run
    assert "The bus run" not in text  # not a HIL run


def test_the_hil_paragraph_reports_the_run_it_has(paper_summary):
    s = copy.deepcopy(paper_summary)
    plant = {"mode": "realtime", "late_commands": 3, "missed_deadlines": 1, "ticks_done": 5000}
    s["scenarios"]["roll"]["hil"] = {"frames_total": 11005, "plant": plant}
    (para,) = explain.hil_timing(s)
    assert "roll: 11005 frames in realtime mode, 3 late commands and 1 missed deadlines in 5001 ticks" in para


def _as_run_of(summary: dict, controller: str | None = None, model: str | None = None) -> dict:
    s = copy.deepcopy(summary)
    if controller is not None:
        s["config"]["controller"] = controller
    if model is not None:
        for block in s["scenarios"].values():
            block["model"] = model
    return s


@pytest.mark.parametrize("controller", ["reference", "firmware", "firmware over CAN (lockstep)"])
def test_the_papers_controller_on_the_papers_model_is_a_reproduction(paper_summary, controller, tmp_path):
    from hil.analysis.report import write_report

    s = _as_run_of(paper_summary, controller)
    assert explain.title(s) == "Passive vs semi-active ride: our reproduction beside the paper"
    (para,) = explain.what_this_run_is(s)
    assert para.startswith("**A reproduction.**") and "roll, pitch and combined tests" in para
    assert "We keep the paper's law and gains" in explain.explanations(s)
    write_report(s, tmp_path / "report.md")
    assert "(groundhook)" not in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize(
    ("controller", "model", "law", "why"),
    [
        ("groundhook", None, "groundhook", "its controller is not the paper's modified skyhook"),
        ("sh_add", None, "SH-ADD", "its controller is not the paper's modified skyhook"),
        ("reference", "vehicle", "the paper's modified skyhook", "its plant is not the paper's car"),
        (
            "hybrid",
            "vehicle",
            "hybrid skyhook-groundhook",
            "its controller is not the paper's modified skyhook",
        ),
    ],
)
def test_another_law_or_model_is_compared_beside_the_paper_as_what_it_is(
    paper_summary, controller, model, law, why, tmp_path
):
    from hil.analysis.report import write_report

    s = _as_run_of(paper_summary, controller, model)
    agree_or_not = s["scenarios"]["roll"]["improvement_pct"]
    agree_or_not["heave"] = -abs(agree_or_not["heave"])  # a sign the paper's heave does not have
    title = explain.title(s)
    beside = (
        "the paper's results on its own car" if controller == "reference" else "the paper's modified skyhook"
    )
    assert "reproduction" not in title and law in title and title.endswith(f", beside {beside}")
    assert f"`{model or 'paper'}` model" in title
    (para,) = explain.what_this_run_is(s)
    assert para.startswith("**Not a reproduction.**") and why in para
    assert explain.law_text(controller) in para
    text = explain.explanations(s)
    assert "We keep the paper's law and gains and do not tune" not in text
    assert f"**Where {law} on the `{model or 'paper'}` model agrees with the paper.**" in text
    if controller != "reference":
        assert f"The paper ran its modified skyhook, not {law}" in text
    if model is not None:
        assert f"the `{model}` model is not the paper's car" in text
    write_report(s, tmp_path / "report.md")
    report = (tmp_path / "report.md").read_text()
    assert report.startswith(f"# {title}\n") and "our reproduction" not in report
    assert para in report
    if controller != "reference":
        assert f"| semi-active: ours ({explain.law_label(controller)}) |" in report
        assert f"| desired force ({explain.law_label(controller)}) |" in report


def test_a_run_of_no_paper_test_is_compared_with_nothing(paper_summary):
    s = {"config": {"controller": "reference"}, "scenarios": {"mine": paper_summary["scenarios"]["roll"]}}
    assert (
        explain.title(s) == "Passive vs semi-active ride: the paper's modified skyhook on the `paper` model"
    )
    (para,) = explain.what_this_run_is(s)
    assert para.startswith("**No paper test.**") and "nothing here is compared with the paper" in para


def test_the_damper_named_in_the_currents_paragraph_is_the_runs(paper_summary):
    (para,) = explain.currents_and_forces(paper_summary)
    assert "the paper's damper curves are not published" in para
    s = copy.deepcopy(paper_summary)
    for block in s["scenarios"].values():
        block["damper"]["design"] = "vehicle"
    (para,) = explain.currents_and_forces(s)
    assert "our `vehicle` damper is another design than the paper's" in para


def test_a_document_depends_on_the_firmware_modules_its_runs_import_and_on_the_calibrations():
    """The generated documents' digests take the firmware modules their code imports (and the
    committed calibrations, loaded by name), not the diagnostic task or XCP."""
    from hil.analysis import manoeuvre_results, sensing_results

    for module in (sensing_results, manoeuvre_results):
        firmware = {m for m in module.INPUTS if m.startswith("firmware_py")}
        assert {"firmware_py.ecu", "firmware_py.calibration", "firmware_py.calibration_vehicle"} <= firmware
        assert not firmware & {"firmware_py.diag", "firmware_py.xcp", "firmware_py.uds", "firmware_py.dem"}
