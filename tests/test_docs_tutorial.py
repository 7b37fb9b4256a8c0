"""The documentation's tutorial (docs/two-lines.md) runs as written: its Python code blocks, in order, in one
namespace (the page's own asserts check the bounds it stores)."""

import re
from pathlib import Path

PAGE = Path(__file__).resolve().parents[1] / "docs" / "two-lines.md"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)


def test_the_tutorial_page_runs_as_written():
    blocks = BLOCK.findall(PAGE.read_text())
    assert len(blocks) >= 4, "the tutorial's code blocks"
    namespace: dict = {}
    for number, block in enumerate(blocks):
        exec(compile(block, f"{PAGE.name} block {number}", "exec"), namespace)  # noqa: S102 - our own page
    assert type(namespace["loss"].value_estimator).__name__ == "LowerBoundedTDEstimator"
    assert namespace["finite"].sum() > 0
