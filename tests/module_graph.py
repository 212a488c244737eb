#!/usr/bin/env python3
"""The module graph, drawn from the CMake targets and checked:
- every folder of src/endoscale is one target of the same name (so that an include path
  endoscale/<folder>/x.h is also where the installed header lies);
- a header includes only its own target's headers and those of targets it depends on publicly
  (directly or through them), a source file also those of its private dependencies;
- the graph has no cycle;
- docs/DESIGN.md's module graph (between the module-graph markers) is this graph.
  module_graph.py ROOT [--write]   (--write puts the graph into docs/DESIGN.md)
"""
import os
import re
import sys

root = sys.argv[1]
src = os.path.join(root, "src", "endoscale")
problems = []
public, private = {}, {}
for folder in sorted(os.listdir(src)):
    cmake = os.path.join(src, folder, "CMakeLists.txt")
    if not os.path.isfile(cmake):
        continue
    text = open(cmake, encoding="utf-8").read()
    blocks = re.findall(r"endoscale_library\((.*?)\)\s*$", text, re.S | re.M)
    if len(blocks) != 1:
        problems.append(f"{folder}: {len(blocks)} endoscale_library() calls, expected one")
        continue
    block = blocks[0]
    name = re.search(r"NAME\s+(\w+)", block).group(1)
    if name != folder:
        problems.append(f"{folder}: its target is named {name}")
    def deps(keyword):
        m = re.search(keyword + r"\s+(.*?)(?=\b(?:SRCS|HDRS|DEPS|PRIVATE_DEPS)\b|$)", block, re.S)
        return sorted(set(re.findall(r"endoscale::(\w+)", m.group(1)))) if m else []
    public[folder] = deps(r"(?<!PRIVATE_)DEPS")
    private[folder] = deps("PRIVATE_DEPS")

def closure(target, seen=None):
    seen = set() if seen is None else seen
    for d in public.get(target, []):
        if d not in seen:
            seen.add(d)
            closure(d, seen)
    return seen

# Cycles.
state = {}
def visit(t, path):
    if state.get(t) == 1:
        problems.append("cycle: " + " -> ".join(path + [t]))
        return
    if state.get(t) == 2:
        return
    state[t] = 1
    for d in public.get(t, []) + private.get(t, []):
        visit(d, path + [t])
    state[t] = 2
for t in public:
    visit(t, [])

# Includes.
for folder in public:
    allowed_h = {folder} | closure(folder)
    allowed_cc = set(allowed_h)
    for d in private[folder]:
        allowed_cc |= {d} | closure(d)
    for name in sorted(os.listdir(os.path.join(src, folder))):
        if not (name.endswith(".h") or name.endswith(".cc")) or name.endswith("_test.cc"):
            continue
        text = open(os.path.join(src, folder, name), encoding="utf-8").read()
        for used in set(re.findall(r'#include "endoscale/(\w+)/', text)):
            allowed = allowed_h if name.endswith(".h") else allowed_cc
            if used not in allowed:
                problems.append(f"{folder}/{name} includes endoscale/{used}/ without depending on "
                                f"endoscale::{used}" + (" publicly" if name.endswith(".h") else ""))

lines = []
for t in sorted(public, key=lambda t: (len(closure(t)), t)):
    line = f"    {t:<13} <- " + (", ".join(public[t]) if public[t] else "(none)")
    if private[t]:
        line += "; privately " + ", ".join(private[t])
    lines.append(line)
graph = "\n".join(lines) + "\n"

design = os.path.join(root, "docs", "DESIGN.md")
text = open(design, encoding="utf-8").read()
begin, end = "<!-- module-graph begin -->\n", "<!-- module-graph end -->"
if begin not in text or end not in text:
    problems.append("docs/DESIGN.md has no module-graph markers")
else:
    i, j = text.index(begin) + len(begin), text.index(end)
    documented = text[i:j].strip("`\n")
    if "--write" in sys.argv:
        text = text[:i] + "```\n" + graph + "```\n" + text[j:]
        open(design, "w", encoding="utf-8").write(text)
    elif documented.strip() != graph.strip():
        problems.append("docs/DESIGN.md's module graph differs from CMake's; the graph is:\n" + graph)
if problems:
    print("module-graph: problems:\n" + "\n".join(problems))
    sys.exit(1)
print(f"module-graph: {len(public)} targets, one per folder, includes follow the dependencies, "
      "docs/DESIGN.md agrees")
