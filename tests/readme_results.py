#!/usr/bin/env python3
"""The README quotes the committed results: every row of results/table1.md and table3.md must
appear in README.md verbatim (scripts/make_results.sh re-makes them; the README is then
updated with them)."""
import os
import sys

root = sys.argv[1]
readme = open(os.path.join(root, "README.md"), encoding="utf-8").read()
missing = []
for table in ("table1.md", "table3.md"):
    for line in open(os.path.join(root, "results", table), encoding="utf-8"):
        if line.strip() and line.strip() not in readme:
            missing.append(f"{table}: {line.strip()}")
if missing:
    print("README.md does not quote results/ as committed:\n" + "\n".join(missing))
    sys.exit(1)
print("readme-results: the README quotes results/table1.md and table3.md")
