#!/usr/bin/env python3
"""Draws docs/img/architecture.svg: the libraries as boxes, arrows to what
each may include (the table in docs/architecture.md, "Layers")."""
import re
import sys
from pathlib import Path

root = Path(__file__).resolve().parent.parent
doc = (root / "docs/architecture.md").read_text()
section = doc[doc.index("\n## Layers"):]
section = section[:section.index("\n## ", 1)]
rows = re.findall(r"^\| `(\w+)/` \| `([\w ()]+)` \| ([^|]*)\|", section, re.M)
deps = {f: [d.strip() for d in m.split(",") if d.strip() not in ("", "-", "any")] for f, _, m in rows}
deps["tools"] = ["pipeline"]

# Rank = longest path to core; boxes of one rank side by side.
rank = {}
def r(f):
    if f not in rank:
        rank[f] = 0 if not deps.get(f) else 1 + max(r(d) for d in deps[f])
    return rank[f]
for f in deps:
    r(f)
by_rank = {}
for f in sorted(deps, key=lambda f: (rank[f], f)):
    by_rank.setdefault(rank[f], []).append(f)

W, H, BW, BH, GAP_Y = 760, 110 * (len(by_rank)) + 20, 140, 44, 110
pos = {}
for k, fs in by_rank.items():
    step = W / (len(fs) + 1)
    for i, f in enumerate(fs):
        pos[f] = (step * (i + 1), H - 40 - k * GAP_Y)
out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif" font-size="14">',
       '<defs><marker id="a" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="7" markerHeight="7" orient="auto">'
       '<path d="M0,0 L10,5 L0,10 z" fill="#555"/></marker></defs>',
       '<rect width="100%" height="100%" fill="white"/>']
for f, ds in deps.items():
    if f == "tools":
        continue
    x0, y0 = pos[f]
    for d in ds:
        # only the direct edges: skip d if reachable through another dependency
        if any(d in deps.get(o, []) or d in [x for y in deps.get(o, []) for x in deps.get(y, [])] for o in ds if o != d):
            continue
        x1, y1 = pos[d]
        out.append(f'<line x1="{x0:.0f}" y1="{y0 + BH / 2:.0f}" x2="{x1:.0f}" y2="{y1 - BH / 2:.0f}" stroke="#555" marker-end="url(#a)"/>')
x0, y0 = pos["tools"]
x1, y1 = pos["pipeline"]
out.append(f'<line x1="{x0:.0f}" y1="{y0 + BH / 2:.0f}" x2="{x1:.0f}" y2="{y1 - BH / 2:.0f}" stroke="#555" marker-end="url(#a)"/>')
for f, (x, y) in pos.items():
    lib = dict((a, b) for a, b, _ in rows).get(f, "evortho (exe)")
    out.append(f'<rect x="{x - BW / 2:.0f}" y="{y - BH / 2:.0f}" width="{BW}" height="{BH}" rx="6" fill="#e8f0fe" stroke="#345"/>')
    out.append(f'<text x="{x:.0f}" y="{y - 3:.0f}" text-anchor="middle" font-weight="bold">{f}/</text>')
    out.append(f'<text x="{x:.0f}" y="{y + 14:.0f}" text-anchor="middle" font-size="11" fill="#444">{lib}</text>')
out.append(f'<text x="10" y="18" font-size="12" fill="#444">arrow = may include (direct edges only; tools/ may include any library)</text>')
out.append("</svg>")
dst = root / "docs/img/architecture.svg"
dst.write_text("\n".join(out) + "\n")
print(dst, file=sys.stderr)
