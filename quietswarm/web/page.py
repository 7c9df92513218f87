"""One page from the assets: the template, its style and its scripts inlined, and any data.

Nothing the page loads comes from elsewhere: no CDN, no font, no image by address. Data goes in
as JSON inside a script element, with every "<" and every "://" escaped (JSON's \\u003c and
\\/), so no text from a record, a scenario's description say, can close the element or put an
address into the file.
"""

from __future__ import annotations

import json
from importlib import resources

ASSETS = resources.files("quietswarm.web") / "assets"


def asset(name: str) -> str:
    return (ASSETS / name).read_text(encoding="utf-8")


def inline_json(value) -> str:
    text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace("://", ":\\/\\/")


def render(title: str, scripts: list[str], data=None) -> str:
    """The page; ``scripts``: asset names, in order; ``data``: JSON-ready, or None."""
    script = "\n".join(asset(name) for name in scripts).replace("</script", "<\\/script")
    block = ("" if data is None else
             f'<script type="application/json" id="qs-data">{inline_json(data)}</script>')
    html = asset("page.html")
    for key, value in (("__TITLE__", _html_text(title)), ("__CSS__", asset("swarm.css")),
                       ("__DATA__", block), ("__SCRIPT__", script)):
        html = html.replace(key, value, 1)
    return html


def _html_text(text: str) -> str:
    return (text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace("://", ":&#47;&#47;"))
