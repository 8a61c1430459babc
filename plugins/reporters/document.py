"""A report as a list of blocks, rendered to Markdown and to one self-contained HTML file.

The HTML embeds every figure as a base64 PNG data URI and has no external asset
(no stylesheet, font or script from the network), so it works offline and can be
mailed as one file.  A short inline script writes the number of figures that
failed to load into ``#figure-check`` (read by the headless-browser test).
"""

from __future__ import annotations

import base64
import html
from dataclasses import dataclass, field
from pathlib import Path

from .tables import Table, fmt, to_markdown

__all__ = ["Document", "Figure"]


@dataclass(frozen=True)
class Figure:
    """A saved figure: its caption, its PNG file and its SVG file if one was written."""

    caption: str
    png: Path
    svg: Path | None = None


@dataclass
class Document:
    title: str
    blocks: list[tuple[str, object]] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        self.blocks.append(("h", (level, text)))

    def text(self, text: str) -> None:
        self.blocks.append(("p", text))

    def bullets(self, items: list[str]) -> None:
        if items:
            self.blocks.append(("ul", list(items)))

    def table(self, table: Table) -> None:
        self.blocks.append(("table", table))

    def figure(self, fig: Figure) -> None:
        self.blocks.append(("fig", fig))

    # -------------------------------------------------------------- Markdown
    def markdown(self, base: Path) -> str:
        out = [f"# {self.title}", ""]
        for kind, obj in self.blocks:
            if kind == "h":
                level, text = obj
                out += ["#" * level + " " + text, ""]
            elif kind == "p":
                out += [str(obj), ""]
            elif kind == "ul":
                out += [f"- {item}" for item in obj] + [""]
            elif kind == "table":
                out += [f"**{obj.title}**", "", to_markdown(obj.frame), ""]
                if obj.note:
                    out += [f"*{obj.note}*", ""]
            elif kind == "fig":
                svg = f" ([SVG]({obj.svg.relative_to(base).as_posix()}))" if obj.svg is not None else ""
                out += [f"![{obj.caption}]({obj.png.relative_to(base).as_posix()})", "",
                        f"*{obj.caption}*{svg}", ""]
        return "\n".join(out)

    # -------------------------------------------------------------- HTML
    def html(self) -> str:
        e = html.escape
        body: list[str] = [f"<h1>{e(self.title)}</h1>"]
        n_fig = 0
        for kind, obj in self.blocks:
            if kind == "h":
                level, text = obj
                body.append(f"<h{level}>{e(text)}</h{level}>")
            elif kind == "p":
                body.append(f"<p>{e(str(obj))}</p>")
            elif kind == "ul":
                body.append("<ul>" + "".join(f"<li>{e(i)}</li>" for i in obj) + "</ul>")
            elif kind == "table":
                df = obj.frame
                head = "".join(f"<th>{e(str(c))}</th>" for c in df.columns)
                rows = "".join("<tr>" + "".join(f"<td>{e(fmt(v))}</td>" for v in rec) + "</tr>"
                               for rec in df.itertuples(index=False))
                note = f"<p class='note'>{e(obj.note)}</p>" if obj.note else ""
                body.append(f"<figure class='table' id='table-{e(obj.key)}'><figcaption>{e(obj.title)}</figcaption>"
                            f"<table><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>{note}</figure>")
            elif kind == "fig":
                n_fig += 1
                data = base64.b64encode(obj.png.read_bytes()).decode("ascii")
                body.append(f"<figure class='plot'><img alt='{e(obj.caption)}' src='data:image/png;base64,{data}'>"
                            f"<figcaption>{e(obj.caption)}</figcaption></figure>")
        body.append(f"<p id='figure-check' data-figures='{n_fig}'>figures: {n_fig}</p>")
        return _PAGE.format(title=e(self.title), body="\n".join(body))


_PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ font-family: sans-serif; max-width: 1200px; margin: 2em auto; padding: 0 1em; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.85em; margin: 0.5em 0; }}
th, td {{ border: 1px solid #bbb; padding: 2px 6px; text-align: right; }}
th {{ background: #eee; }}
td:first-child, th:first-child {{ text-align: left; }}
figure {{ margin: 1em 0; }}
figcaption {{ font-weight: bold; margin-bottom: 0.3em; }}
figure.plot figcaption {{ font-weight: normal; font-style: italic; }}
img {{ max-width: 100%; }}
.note {{ font-size: 0.8em; color: #555; }}
</style></head>
<body>
{body}
<script>
window.addEventListener("load", function () {{
  var imgs = document.querySelectorAll("img");
  var broken = 0;
  imgs.forEach(function (im) {{ if (!im.complete || im.naturalWidth === 0) broken += 1; }});
  var p = document.getElementById("figure-check");
  p.setAttribute("data-broken", String(broken));
  p.setAttribute("data-loaded", String(imgs.length - broken));
  p.textContent = "figures: " + imgs.length + ", failed to load: " + broken;
}});
</script>
</body></html>
"""
