"""Every relative link and image of the docs names a file that exists (generated files live in
docs/results/; a page that still points at the old place fails here)."""

from __future__ import annotations

import re

from tests.helpers import ROOT


def test_every_relative_link_in_the_docs_resolves():
    pages = [*sorted((ROOT / "docs").rglob("*.md")), ROOT / "README.md"]
    broken = []
    for page in pages:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text()):
            if not target.startswith(("http://", "https://", "mailto:")) and not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not broken, "links to nothing (generated files are in docs/results/):\n" + "\n".join(broken)
