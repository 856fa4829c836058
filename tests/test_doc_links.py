"""Every relative link in the README and docs/ points at a file that exists and, with ``#anchor``, at a
heading or ``<a id>`` of that file, so a moved section or renamed heading shows here and not to a reader."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINK = re.compile(r"\]\(([^)#\s]*)(?:#([^)\s]+))?\)")


def anchors(text: str) -> set[str]:
    """The anchors a markdown file offers: explicit ``<a id>`` and GitHub's slugs of its headings."""
    found = set(re.findall(r'<a id="([^"]+)"', text))
    for heading in re.findall(r"^#+ (.+)$", text, re.M):
        found.add(re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-"))
    return found


def test_every_relative_link_and_anchor_resolves():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    broken, checked = [], 0
    for source in files:
        for target, anchor in LINK.findall(source.read_text()):
            if target.startswith(("http://", "https://", "mailto:")):
                continue
            path = (source.parent / target) if target else source
            checked += 1
            if not path.exists():
                broken.append(f"{source.name}: {target} (no such file)")
            elif anchor and (path.suffix != ".md" or anchor not in anchors(path.read_text())):
                broken.append(f"{source.name}: {target}#{anchor} (no such anchor)")
    assert checked > 50, "the link pattern no longer matches the docs' links"
    assert not broken, "\n".join(broken)
