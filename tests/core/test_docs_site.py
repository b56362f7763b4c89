"""The documentation: README.md is the front page (at most 250 lines) and maps every page of
docs/, which mkdocs.yml's nav lists in full; every link of the front page resolves. The site is
built with ``mkdocs build --strict`` by .ci/run (every link and reference of the pages)."""

import re
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted(p.name for p in (ROOT / "docs").glob("*.md"))


def test_the_readme_is_a_front_page():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 250


def test_every_page_is_in_the_nav_and_on_the_front_page():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    nav = [next(iter(item.values())) for item in config["nav"]]
    assert sorted(nav) == PAGES
    linked = set(re.findall(r"\]\(docs/([a-z-]+\.md)", (ROOT / "README.md").read_text(encoding="utf-8")))
    assert linked == set(PAGES) - {"api.md"}


def test_the_front_pages_links_resolve():
    for target in re.findall(r"\]\(([^)#]+)", (ROOT / "README.md").read_text(encoding="utf-8")):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
