"""MkDocs hooks of the documentation site: pages made from the repository rather than copied into docs/.

- ``config-reference.md`` gets the reference made from the config dataclasses
  (:func:`torchrl_lb.trainer.reference.config_reference`) in place of its marker;
- ``benchmarks.md`` is the repository's BENCHMARKS.md, its links into ``docs/`` made relative to the site.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = "<!-- config reference -->"


def on_page_markdown(markdown: str, page, config, files) -> str:
    source = page.file.src_uri
    if source == "config-reference.md":
        from torchrl_lb.trainer.reference import config_reference

        if MARKER not in markdown:
            raise ValueError(f"config-reference.md lost its marker {MARKER!r}")
        return markdown.replace(MARKER, config_reference())
    if source == "benchmarks.md":
        text = (ROOT / "BENCHMARKS.md").read_text()
        return re.sub(r"\]\(docs/", "](", text)
    return markdown
