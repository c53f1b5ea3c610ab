"""The pages: README.md short and linking every docs page, every relative link and anchor resolving, and the
reference pages equal to the code's own definitions (parameters, topics, exit codes)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from conftest import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
_FENCE = re.compile(r"^\s*```")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (letters, digits, _ and - kept), spaces -> -."""
    text = re.sub(r"`", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    out, inside = set(), False
    for line in page.read_text().splitlines():
        if _FENCE.match(line):
            inside = not inside
        elif not inside and line.startswith("#"):
            out.add(slug(line.lstrip("#")))
    return out


def broken_links(page: Path) -> list[str]:
    """The relative links of ``page`` (``file``, ``file#anchor``, ``#anchor``) that do not resolve."""
    bad, inside = [], False
    for n, line in enumerate(page.read_text().splitlines(), 1):
        if _FENCE.match(line):
            inside = not inside
            continue
        if inside:
            continue
        for m in _LINK.finditer(re.sub(r"`[^`]*`", "", line)):
            target = m.group(1) or m.group(2)
            if re.match(r"[a-z]+:", target):
                continue  # http:, https:, mailto:
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                where = dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest
                bad.append(f"{page.name}:{n}: {target} (no {where})")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                bad.append(f"{page.name}:{n}: {target} (no heading #{anchor} in {dest.name})")
    return bad


def test_the_readme_is_a_front_page_that_links_every_docs_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    linked = {m.group(1) for m in re.finditer(r"\]\((docs/[^)#\s]+)", readme)}
    assert {f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md")} <= linked


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_relative_link_and_anchor_resolves(page):
    assert broken_links(page) == []


def test_the_link_check_finds_a_missing_page_and_a_missing_anchor(tmp_path):
    (tmp_path / "a.md").write_text("# Title\n\n## The graph: running it\n\n[x](b.md) [y](#the-graph-running-it) "
                                   "[z](#nope) [w](a.md#title) `[not](a link)`\n```\n[inside](a fence)\n```\n")
    assert [b.split(": ", 1)[1].split(" ")[0] for b in broken_links(tmp_path / "a.md")] == ["b.md", "#nope"]
    assert slug("Sensing — not in the paper — heli_sim/sensor.py") == "sensing--not-in-the-paper--heli_simsensorpy"


def test_the_parameters_page_is_the_specs():
    from heli_bringup.reference import parameters_page

    assert (ROOT / "docs" / "parameters.md").read_text() == parameters_page(), \
        "docs/parameters.md is stale: python -m heli_bringup.reference > docs/parameters.md"


def test_the_topics_table_names_every_topic_with_its_type():
    """docs/graph.md's topics table: one row per topic of heli_msgs_py.interface.TOPICS (and the driver's rig
    state), with its type (the rest of each row is prose), and none else."""
    from heli_msgs_py.interface import RIG_STATE_TOPIC, TOPIC_TYPES, TOPICS, message_class

    text = (ROOT / "docs" / "graph.md").read_text()
    rows = re.findall(r"^\| `(/[^`]+)` \| ([a-z_]+/[A-Za-z0-9]+) \|", text, re.M)
    by_topic = {v: k for k, v in TOPICS.items()}
    assert sorted(t for t, _ in rows) == sorted([*TOPICS.values(), RIG_STATE_TOPIC])
    for topic, typ in rows:
        pkg, name = typ.split("/")
        want = TOPIC_TYPES.get(by_topic.get(topic, ""), "sensor_msgs/msg/JointState")  # the rig state's
        if want is not None:
            assert want == f"{pkg}/msg/{name}", topic
        assert message_class(f"{pkg}/msg/{name}") is not None


def test_the_performance_page_is_rendered_from_the_bench_results():
    """Every figure of docs/performance.md's measured part comes from docs/bench/*.json (heli bench --markdown)."""
    from heli_bringup.bench.page import BEGIN, END, render, results

    bench = ROOT / "docs" / "bench"
    assert results(bench), "no bench result in docs/bench (heli bench --json docs/bench/<date>-<label>.json)"
    text = (ROOT / "docs" / "performance.md").read_text()
    part = text[text.index(BEGIN):text.index(END) + len(END)]
    assert part == render(bench), "docs/performance.md is stale: heli bench --markdown docs/bench"


def test_the_bench_page_renders_a_result_file(tmp_path):
    """A result written by heli bench --json (here a soak's) becomes a dated section naming its machine."""
    import json

    from heli_bringup.bench.page import BEGIN, END, render, rewrite

    res = {"soak_minutes": 1.0, "date": "2026-01-02T03:04:05+00:00", "exit_code": 0, "wall_s": 70.0,
           "minutes": [{"minute": 0, "fresh_pct": 99.9, "stale": 30}], "rss_growth_pct": {"heli_composed": 0.1},
           "lost": 0, "bag_bytes_per_minute": [6.1e6], "machine": {"cpus": 2, "cpu": "a CPU"}, "cpu_pct": {},
           "rss_mb": {"heli_composed": [198.0, 198.2]}, "latency_ms_p50": 0.1, "latency_ms_p99": 0.2}
    (tmp_path / "2026-01-02-soak.json").write_text(json.dumps(res))
    try:
        text = render(tmp_path)
    except KeyError as e:  # the soak table reads a figure this sketch of a result lacks: name it
        raise AssertionError(f"the soak table needs {e}") from None
    assert text.startswith(BEGIN) and text.endswith(END)
    assert "### 2026-01-02: soak, 1 min" in text and "2 CPUs (a CPU)" in text
    page = tmp_path / "page.md"
    page.write_text(f"intro\n{BEGIN}\nold\n{END}\nrest\n")
    assert rewrite(page, tmp_path) and page.read_text() == f"intro\n{text}\nrest\n"
    assert not rewrite(page, tmp_path)
