"""docs/campaigns.md is the guide plus the reference generated from the campaign models."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent


def test_the_campaign_docs_are_fresh():
    from app.campaign.docs import DOC, text

    assert DOC.read_text(encoding="utf-8") == text(), \
        "stale: run `.venv/bin/python -m app.campaign.docs`"


def test_the_readme_points_at_them():
    assert "docs/campaigns.md" in (ROOT / "README.md").read_text(encoding="utf-8")
