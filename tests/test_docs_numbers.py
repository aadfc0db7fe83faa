"""The run times and claim counts the pages quote come from one source each.

Run times: the registry's measured ``quick_seconds`` and ``full_seconds``
(:func:`~openmm_granular.paper.registry.typical_minutes`, which ``reproduce --help``
prints) and the latest ``reproduce --full --workers 2`` of ``docs/results``.  Claim
counts: the latest ``reproduce --quick`` report of ``docs/results``.  The pages had
``--full`` in "15–31 min" and in "hours on a CPU", the tests in "about 7" and "4–5"
minutes, and per-protocol times 5–10× the measured ones.  Wall-clock minutes, no physics.
"""

import re
from pathlib import Path

import pytest

from openmm_granular import cli
from openmm_granular.paper import registry

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
PAGES = {name: (ROOT / name).read_text() for name in ("README.md", "docs/getting-started.md")}


def _minutes(x):
    return int(x + 0.5)


def _latest(pattern):
    """The newest results folder matching ``pattern`` (dated names sort by date)."""
    folders = sorted(RESULTS.glob(pattern))
    assert folders, f"no docs/results/{pattern}"
    return folders[-1]


def _latest_full_on_two_workers():
    """The timings.txt of the newest ``reproduce --full --workers 2`` of docs/results."""
    return [t for t in sorted(RESULTS.glob("reproduce-full-*/timings.txt"))
            if "--workers 2" in t.read_text().splitlines()[0]][-1]


def _real_minutes(timings):
    """The ``real XmY.Ys`` of a timings.txt header, in minutes."""
    m, s = re.search(r"real (\d+)m([\d.]+)s", timings.read_text()).groups()
    return int(m) + float(s) / 60


@pytest.mark.parametrize("page", PAGES)
def test_the_quick_and_full_times_a_page_quotes_are_the_registrys(page):
    text = " ".join(PAGES[page].split())
    quick = re.search(r"report with each claim of the paper beside what we measure \(about "
                      r"(\d+) minutes on 2 cores", text)
    assert quick and int(quick[1]) == _minutes(registry.typical_minutes(quick=True))
    full = re.search(r"`--full` runs the paper's sizes \(N = 4000: about (\d+) minutes on 2 "
                     r"cores one protocol at a time, about (\d+) with `--workers 2`", text)
    assert full, f"{page} does not quote --full's time as the others do"
    assert int(full[1]) == _minutes(registry.typical_minutes(quick=False))
    latest = _real_minutes(_latest_full_on_two_workers())
    assert abs(int(full[2]) - latest) <= 1.5
    for sentence in re.split(r"(?<=[.;])\s", text):
        assert not ("--full" in sentence and "hours" in sentence), sentence


def test_the_pages_quote_one_time_for_the_tests():
    times = {page: re.findall(r"about (\d+)(?:–\d+)? minutes on 2 cores?,? measured",
                              " ".join(text.split())) for page, text in PAGES.items()}
    assert all(len(t) == 1 for t in times.values()), times
    assert len({t[0] for t in times.values()}) == 1, times


def test_reproduce_help_quotes_the_registrys_times(capsys):
    assert cli.main(["reproduce", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"about {_minutes(registry.typical_minutes(quick=True))} min on 2 cores" in text
    assert f"about {_minutes(registry.typical_minutes(quick=False))} min on 2 cores" in text
    assert "GPU" not in text  # --full is minutes on a CPU, not a GPU's job


def test_each_protocol_time_on_the_paper_page_is_the_registrys():
    """``run NAME --quick  # ... (~Q s; full: ~F min)``: within a factor 2 of the registry."""
    quoted = re.findall(r"run (\w+) --quick .*\(~(\d+) s; full: ~(\d+) min\)",
                        (ROOT / "docs" / "paper.md").read_text())
    assert {name for name, *_ in quoted} >= {"fig2a", "fig2a_inset", "fig2b", "fig2c",
                                             "fluid_state"}
    for name, quick, full in quoted:
        p = registry.get(name)
        assert p.quick_seconds / 2 <= int(quick) <= 2 * p.quick_seconds, name
        assert p.full_seconds / 2 <= 60 * max(int(full), 0.5) <= 2 * p.full_seconds, name


def test_the_quick_claim_counts_the_readme_quotes_are_the_latest_quick_reports():
    report = (_latest("reproduce-quick-*") / "report.md").read_text()
    counts = re.search(r"(\d+) claims: (\d+) agrees, (\d+) disagrees, (\d+) inconclusive, "
                       r"(\d+) reported", report).groups()
    quoted = re.search(r"`reproduce --quick` tests (\d+) claims of the paper at small sizes: "
                       r"(\d+) agree, (\d+) disagree, (\d+) are inconclusive .* and (\d+) are "
                       r"reported", " ".join(PAGES["README.md"].split())).groups()
    assert quoted == counts
    assert sum(map(int, counts[1:])) == int(counts[0])


def test_the_performance_headlines_are_the_benchmarks_and_the_results():
    text = " ".join((ROOT / "docs" / "performance.md").read_text().split())
    lo, hi = map(float, re.search(r"\| (\d\.\d+)–(\d\.\d+) of LAMMPS's time per step",
                                  text).groups())
    bench = (ROOT / "benchmarks" / "README.md").read_text()
    summary = bench[bench.index("Summary (ours / the fastest LAMMPS style"):]
    summary = summary[:summary.index("\n\n", summary.index("|---"))]
    ratios = [float(row.split("|")[-2]) for row in summary.splitlines()
              if re.match(r"\| \d+ \| \d \|", row)]
    assert len(ratios) == 6 and (lo, hi) == (min(ratios), max(ratios))
    full = re.search(r"about (\d+) min with `--workers 2` \(([\d.]+) min, code of `(\w+)`\)",
                     text)
    timings = _latest_full_on_two_workers()
    assert full and float(full[2]) == round(_real_minutes(timings), 1)
    assert full[3] in timings.read_text().splitlines()[0]  # the commit that made it
