#!/usr/bin/env python3
"""Relative links in the repository's Markdown: every link, image and reference definition in each tracked `*.md`
(outside the kept run data under docs/data/, whose README is checked) whose target is a path (not a URL, not `#anchor` alone) must name a file
or folder that exists, resolved from the document's own folder. Code blocks and `code spans` are not links.
Prints each broken link as FILE:LINE: TARGET and exits 1 when there is any; no network.

usage: scripts/ci/check-links.py   (from anywhere in the checkout; needs git)"""
import os
import re
import subprocess
import sys

root = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
files = subprocess.run(["git", "ls-files", "*.md"], capture_output=True, text=True, cwd=root,
                       check=True).stdout.split("\n")
INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFDEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$")
HTML = re.compile(r"<(?:img|a)\s[^>]*?(?:src|href)=\"([^\"]+)\"")
broken = 0
checked = 0
for f in files:
    if not f or f.startswith("docs/data/") and f != "docs/data/README.md":
        continue
    here = os.path.dirname(os.path.join(root, f))
    fence = None
    for n, line in enumerate(open(os.path.join(root, f), encoding="utf-8"), 1):
        s = line.lstrip()
        m = re.match(r"(```+|~~~+)", s)
        if m:
            if fence is None:
                fence = m.group(1)[0] * 3
            elif s.startswith(fence):
                fence = None
            continue
        if fence is not None:
            continue
        text = re.sub(r"`+[^`]*`+", "", line)
        targets = [m.group(1) for m in INLINE.finditer(text)] + [m.group(1) for m in HTML.finditer(text)]
        m = REFDEF.match(text)
        if m:
            targets.append(m.group(1))
        for t in targets:
            if re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", t) or t.startswith("#"):
                continue
            path = t.split("#", 1)[0].split("?", 1)[0]
            if not path:
                continue
            checked += 1
            target = os.path.join(root, path.lstrip("/")) if path.startswith("/") else os.path.join(here, path)
            if not os.path.exists(target):
                broken += 1
                print(f"{f}:{n}: {t}")
print(f"check-links: {checked} relative links in {len([f for f in files if f])} documents, {broken} broken",
      file=sys.stderr)
sys.exit(1 if broken else 0)
