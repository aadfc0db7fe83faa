"""The files a newcomer and the ecosystem's tools look for: licence, citation, changelog.

They must agree with the package: the licence pyproject declares, the version it
carries, the paper ``__citation__`` names.  No physics here (no units).
"""

import re
import tomllib
from pathlib import Path

import pytest
import yaml

import openmm_granular

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
HATCH = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["hatch"]


def test_the_licence_file_is_the_mit_licence_pyproject_declares():
    text = (ROOT / "LICENSE").read_text()
    assert PYPROJECT["license"] == "MIT"
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text


def test_the_citation_file_names_this_version_and_the_paper_of_citation():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == openmm_granular.__version__
    assert cff["license"] == PYPROJECT["license"]
    paper = cff["preferred-citation"]
    assert paper["title"].lower() in " ".join(openmm_granular.__citation__.split()).lower()
    assert paper["doi"] in openmm_granular.__citation__
    assert [a["family-names"] for a in paper["authors"]] == ["Upadhyaya", "Gómez", "Vitelli"]
    arxiv = [i["value"] for i in paper["identifiers"]]
    assert arxiv == ["arXiv:1304.6692"] and arxiv[0] in openmm_granular.__citation__


def test_the_version_has_one_definition():
    """pyproject reads it from the package (``__version__``), never writes its own."""
    assert "version" not in PYPROJECT and "version" in PYPROJECT["dynamic"]
    assert HATCH["version"]["path"] == "openmm_granular/__init__.py"
    assert re.search(r'^__version__ = "(.+)"$', (ROOT / HATCH["version"]["path"]).read_text(),
                     re.MULTILINE).group(1) == openmm_granular.__version__


def test_the_changelog_has_this_version_and_a_section_for_what_is_not_released():
    headings = re.findall(r"^## (.+)$", (ROOT / "CHANGELOG.md").read_text(), re.MULTILINE)
    assert headings[0] == "Unreleased"
    assert any(h.split()[0] == openmm_granular.__version__ for h in headings[1:])


@pytest.mark.parametrize("extra, first", [("cuda12", (8, 2)), ("cuda13", (8, 4))])
def test_the_cuda_extras_ask_for_an_openmm_that_has_those_wheels(extra, first):
    """openmm-cuda-12 exists from OpenMM 8.2, openmm-cuda-13 from 8.4 (PyPI): an extra
    accepting an older OpenMM resolves to one without the CUDA platform."""
    (requirement,) = PYPROJECT["optional-dependencies"][extra]
    floor = re.fullmatch(rf"openmm\[{extra}\]>=(\d+)\.(\d+)", requirement)
    assert floor and tuple(map(int, floor.groups())) >= first
