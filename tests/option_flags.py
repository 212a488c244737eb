#!/usr/bin/env python3
"""Every options field the library names in an error (OptionError("Struct.field", ...), or a
"Struct.field" handed to a parser as the thing it parses) has its flag in the CLI's table
(apps/endoscale/cli_vocabulary.cc), so that the CLI's message names what the user typed.
  option_flags.py ROOT
"""
import os
import re
import sys

root = sys.argv[1]
table_text = open(os.path.join(root, "apps", "endoscale", "cli_vocabulary.cc"), encoding="utf-8").read()
table = set(re.findall(r'\{"([^"]+)", "--[a-z0-9-]+", \{', table_text))
named = {}
for folder, _, files in os.walk(os.path.join(root, "src", "endoscale")):
    for name in files:
        if not name.endswith(".cc") or name.endswith("_test.cc"):
            continue
        path = os.path.join(folder, name)
        text = open(path, encoding="utf-8").read()
        fields = set(re.findall(r'OptionError\(\s*"([^"]+)"', text))
        fields |= set(re.findall(r'"([A-Z]\w*Options\.\w+)"', text))
        for f in fields:
            named.setdefault(f, os.path.relpath(path, root))
missing = sorted(f for f in named if f not in table)
for f in missing:
    print(f"{named[f]}: {f} has no flag in apps/endoscale/cli_vocabulary.cc")
if missing:
    sys.exit(1)
print(f"option-flags: {len(named)} fields named by the library, each with its flag")
