"""The documentation against the code: the generated parameter reference, links, and the README's numbers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from thermal_attitude.cli import SUBCOMMANDS, demo
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_the_parameter_reference_is_the_generated_one():
    assert (ROOT / "docs" / "parameters.md").read_text() == P.parameters_markdown(), (
        "docs/parameters.md is stale: run python -m thermal_attitude.model.loader docs")


def test_the_readme_is_at_most_250_lines():
    assert len(README.read_text().splitlines()) <= 250


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.name)
def test_every_relative_link_resolves(page):
    targets = [t.split("#")[0] for t in LINK.findall(page.read_text()) if not re.match(r"[a-z]+:", t)]
    missing = [t for t in targets if t and not (page.parent / t).exists()]
    assert missing == []


def test_every_subcommand_is_in_the_readme():
    text = README.read_text()
    assert [name for name in SUBCOMMANDS if f"thermal-attitude {name}" not in text] == []


def test_the_readme_topic_table_is_the_plant_topic_table():
    from thermal_attitude.topics import planar as M

    rows = dict(re.findall(r"^\| `([^`]+)` \| ([a-z_]+/[A-Za-z0-9]+) \|", README.read_text(), re.M))
    from thermal_attitude.topics import spacecraft as SM

    table = {name: f"{cls.__module__.split('.')[0]}/{cls.__name__}" for name, (cls, _) in M.TOPICS.items()}
    table |= {name: f"{cls.__module__.split('.')[0]}/{cls.__name__}" for name, cls in SM.INPUT_TYPES.items()}
    assert {name: rows.get(name) for name in table} == table


def test_the_readme_prints_what_make_run_prints():
    """The summary quoted under Quick start is the demo's output for the run it describes."""
    params = demo.boom_sunrise_params()
    files = {"CSV": "out/boom_run.csv", "MCAP": "out/boom_run.mcap", "Rerun": "out/boom_run.rrd"}
    printed = demo.format_summary(demo.summarize(params, simulate(params)), 600.0, files)
    assert f"```\n{printed}\n```" in README.read_text()
