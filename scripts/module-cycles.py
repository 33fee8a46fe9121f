#!/usr/bin/env python3
"""Import circles between a crate's top-level modules, from its `use crate::…` lines.

    scripts/module-cycles.py src server/src     # exit 1 and print each circle found

A top-level module is a file `src/x.rs` or a folder `src/x/` (its files count as `x`). An edge
x → y is any `crate::y` path in x's files (use lines and inline paths alike; `super::` stays
inside x). Test modules (`#[cfg(test)]` to the end of a file) are left out: a test may reach
anywhere.
"""
import re
import sys
from pathlib import Path


def modules(src: Path):
    out = {}
    for p in sorted(src.rglob("*.rs")):
        rel = p.relative_to(src)
        top = rel.parts[0][:-3] if len(rel.parts) == 1 else rel.parts[0]
        if top in ("lib", "main"):
            continue
        text = p.read_text()
        cut = text.find("#[cfg(test)]")
        if cut >= 0:
            text = text[:cut]
        out.setdefault(top, "")
        out[top] += text
    return out


def edges(mods):
    g = {m: set() for m in mods}
    for m, text in mods.items():
        for line in text.splitlines():
            line = line.split("//")[0]
            for y in re.findall(r"crate::([a-z_][a-z0-9_]*)", line):
                if y in mods and y != m:
                    g[m].add(y)
            # `use crate::{a::X, b::Y}` groups
            for grp in re.findall(r"crate::\{([^}]*)\}", line):
                for y in re.findall(r"(?:^|,)\s*([a-z_][a-z0-9_]*)", grp):
                    if y in mods and y != m:
                        g[m].add(y)
    return g


def cycles(g):
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def main():
    bad = 0
    for d in sys.argv[1:] or ["src"]:
        g = edges(modules(Path(d)))
        for comp in cycles(g):
            bad += 1
            inner = {m: sorted(g[m] & set(comp)) for m in comp}
            print(f"{d}: import circle between {', '.join(comp)}")
            for m in comp:
                print(f"  {m} → {', '.join(inner[m])}")
    if bad:
        print(f"{bad} circle(s): layer the modules one way (README, \"Layout\"; src/lib.rs)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
