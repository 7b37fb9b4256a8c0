"""Package metadata fit for a library: compatible ranges (no exact pins), the exact tested stack in
constraints.txt, plotting and the trainer as extras, and a Requires-Python that every dependency honours."""

import re
import subprocess
import sys
import tomllib
from importlib.metadata import PackageNotFoundError, metadata, version
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
CORE = [Requirement(line) for line in PROJECT["dependencies"]]
EXTRAS = {name: [Requirement(line) for line in lines] for name, lines in PROJECT["optional-dependencies"].items()}
THIRD_PARTY = [req for req in CORE + sum(EXTRAS.values(), []) if canonicalize_name(req.name) != "torchrl-lb"]


def _constraints() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        line = line.split("#")[0].strip()
        if line:
            name, _, pinned = line.partition("==")
            assert pinned, f"constraints.txt: {line!r} is not an exact pin"
            pins[canonicalize_name(name)] = pinned
    return pins


def _lowest_admitted(specifier: SpecifierSet) -> Version | None:
    """The tightest lower bound of ``specifier`` (None when it has none)."""
    bounds = [Version(spec.version) for spec in specifier if spec.operator in (">=", ">", "==", "~=", "===")]
    return max(bounds) if bounds else None


@pytest.mark.parametrize("requirement", THIRD_PARTY, ids=str)
def test_metadata_gives_ranges_not_pins(requirement):
    assert all(spec.operator not in ("==", "===") for spec in requirement.specifier), (
        f"{requirement} pins an exact version in the package metadata; put exact versions in constraints.txt"
    )


def test_plotting_and_the_trainer_are_extras():
    core = {canonicalize_name(req.name) for req in CORE}
    assert not core & {"matplotlib", "hydra-core", "omegaconf", "gymnasium", "tqdm"}
    assert {"matplotlib", "omegaconf"} <= {canonicalize_name(req.name) for req in EXTRAS["report"]}
    assert {"hydra-core", "gymnasium"} <= {canonicalize_name(req.name) for req in EXTRAS["trainer"]}


def test_the_library_imports_without_the_extras():
    """The two lines need only the core dependencies: importing torchrl_lb pulls in no extra's package (tqdm is
    left out of the check: torchrl itself imports it when it is installed). CI also runs the two lines from a
    venv holding only the wheel and its core dependencies (.ci/run)."""
    code = (
        "import sys, torchrl_lb; "
        "print(sorted(m for m in ('matplotlib', 'hydra', 'omegaconf', 'gymnasium') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_constraints_pin_every_dependency_and_match_the_tested_install():
    pins = _constraints()
    for requirement in THIRD_PARTY:
        name = canonicalize_name(requirement.name)
        assert name in pins, f"constraints.txt does not pin {requirement.name}"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"constraints.txt pins {name}=={pins[name]}, outside the metadata's range {requirement}"
        )
        try:
            installed = version(requirement.name)
        except PackageNotFoundError:
            continue
        assert installed == pins[name], f"{name} {installed} is installed, constraints.txt pins {pins[name]}"


def test_requires_python_holds_for_every_dependency():
    """A dependency whose pinned version needs a newer Python than ours must be given a range that reaches back
    to versions for our oldest Python (matplotlib 3.11 needs 3.11: the range must admit older matplotlibs)."""
    oldest = Version(re.match(r">=\s*([\d.]+)", PROJECT["requires-python"]).group(1))
    for requirement in THIRD_PARTY:
        try:
            needs = metadata(requirement.name).get("Requires-Python")
        except PackageNotFoundError:
            continue
        if not needs or SpecifierSet(needs).contains(f"{oldest}.0") or SpecifierSet(needs).contains(str(oldest)):
            continue
        lowest = _lowest_admitted(requirement.specifier)
        installed = Version(version(requirement.name))
        assert lowest is None or lowest < installed, (
            f"{requirement}: the installed {installed} needs Python {needs}, and the range admits nothing older, "
            f"but the package declares Python {PROJECT['requires-python']}"
        )


def test_a_missing_extra_names_the_extra(monkeypatch):
    from torchrl_lb import report

    monkeypatch.setitem(sys.modules, "matplotlib", None)  # as if not installed
    with pytest.raises(ImportError, match=r"torchrl-lb\[report\]"):
        report.plot_curves([], "eval/return", Path("unused.png"))
