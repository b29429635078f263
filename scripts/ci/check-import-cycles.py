#!/usr/bin/env python3
"""Import cycles between the top-level modules of each crate: for every crate under crates/*/src, a file `foo.rs`
or `foo/mod.rs` (and anything under `foo/`) is module `foo`; `lib.rs` and `main.rs` are the crate root, which is
not a module of the graph. Module `a` depends on module `b` when `a`'s code names `b` by a path from the root:
`use crate::b…`, `crate::b::…`, `crate::{b, …}`, `super::b` where that `super` reaches the root, or a name the root
re-exports from `b` (`pub use b::Name;` in lib.rs, then `crate::Name` or `super::Name`). Comments, strings and
test-only code (an item under `#[cfg(test)]` or `#[cfg(all(test, …))]`, such as `mod tests { … }`) are left
out. Fails (exit 1), printing each cycle as `crate: a → b → a` with where each step is named, when a strongly
connected component of the graph has more than one module.

usage: scripts/ci/check-import-cycles.py [--graph] [CRATES_DIR]   (default: the checkout's crates/; standard library
only; --graph also prints every edge with where it is named)"""
import os
import re
import sys
from collections import deque

root = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", ".."))
args = sys.argv[1:]
show_graph = "--graph" in args
args = [a for a in args if a != "--graph"]
crates_dir = args[0] if args else os.path.join(root, "crates")

TOKEN = re.compile(r"r#[A-Za-z_][A-Za-z0-9_]*|[A-Za-z_][A-Za-z0-9_]*|::|\S")
CHAR = re.compile(r"'(?:\\(?:x[0-9a-fA-F]{2}|u\{[0-9a-fA-F]{1,6}\}|.)|[^\\'\n])'")


def strip(src):
    """The source with comments, string and character literals blanked out (newlines kept for line numbers)."""
    out = []
    i, n = 0, len(src)

    def blank(s):
        return re.sub(r"[^\n]", " ", s)

    while i < n:
        c = src[i]
        if src.startswith("//", i):
            j = src.find("\n", i)
            j = n if j < 0 else j
            out.append(blank(src[i:j]))
            i = j
        elif src.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if src.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif src.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(blank(src[i:j]))
            i = j
        elif (m := re.match(r'(?:b|c)?r(#*)"', src[i:i + 300])) and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_")):
            end = '"' + m.group(1)
            j = src.find(end, i + m.end())
            j = n if j < 0 else j + len(end)
            out.append(blank(src[i:j]))
            i = j
        elif c == '"' or (c in "bc" and src.startswith('"', i + 1) and (i == 0 or not (src[i - 1].isalnum() or src[i - 1] == "_"))):
            j = i + (1 if c == '"' else 2)
            while j < n and src[j] != '"':
                j += 2 if src[j] == "\\" else 1
            out.append(blank(src[i:j + 1]))
            i = j + 1
        elif c == "'" and (m := CHAR.match(src, i)):
            out.append(blank(m.group(0)))
            i = m.end()
        else:
            out.append(c)
            i += 1
    return "".join(out)


def tokens(src):
    code = strip(src)
    line_starts = [0] + [m.end() for m in re.finditer("\n", code)]
    toks = []
    li = 0
    for m in TOKEN.finditer(code):
        while li + 1 < len(line_starts) and line_starts[li + 1] <= m.start():
            li += 1
        toks.append((m.group(0), li + 1))
    return toks


def matching(toks, i):
    """Index just past the bracket group that opens at toks[i]."""
    pairs = {"(": ")", "[": "]", "{": "}"}
    stack = [pairs[toks[i][0]]]
    i += 1
    while i < len(toks) and stack:
        t = toks[i][0]
        if t in pairs:
            stack.append(pairs[t])
        elif stack and t == stack[-1]:
            stack.pop()
        i += 1
    return i


def cfg_implies_test(toks):
    """Whether a `cfg(…)` predicate (its tokens, without `cfg`) holds only under test."""
    def pred(i):
        # returns (implies_test, next index)
        name = toks[i]
        if name == "test":
            return True, i + 1
        if name in ("all", "any", "not") and i + 1 < len(toks) and toks[i + 1] == "(":
            j, args = i + 2, []
            while j < len(toks) and toks[j] != ")":
                v, j = pred(j)
                args.append(v)
                if j < len(toks) and toks[j] == ",":
                    j += 1
            j += 1
            if name == "all":
                return any(args), j
            if name == "any":
                return bool(args) and all(args), j
            return False, j
        # a key, or key = "value" (the string is blanked, so skip to the next separator)
        j = i + 1
        while j < len(toks) and toks[j] not in (",", ")"):
            j += 1
        return False, j

    return bool(toks) and pred(0)[0]


def attribute_is_test(toks):
    words = [t for t, _ in toks]
    return len(words) >= 3 and words[0] == "cfg" and words[1] == "(" and cfg_implies_test(words[2:-1])


def references(toks, file_depth):
    """(name, line, via) for each root-level name this file's non-test code reaches by a path from the root."""
    refs = []
    mods = []  # brace stack: True where the brace opened an inline module
    i, n = 0, len(toks)
    test_item = False
    while i < n:
        t, line = toks[i]
        if t == "#" and i + 1 < n and toks[i + 1][0] in ("[", "!"):
            inner = toks[i + 1][0] == "!"
            start = i + 2 if inner else i + 1
            if start < n and toks[start][0] == "[":
                end = matching(toks, start)
                if attribute_is_test(toks[start + 1:end - 1]):
                    if inner and not mods:
                        return refs  # the whole file is test-only
                    test_item = not inner
                i = end
                continue
        if test_item:
            # skip the item the test attribute is on: to its `;` or through its body
            test_item = False
            j = i
            while j < n and toks[j][0] not in (";", "{"):
                j = matching(toks, j) if toks[j][0] in "([" else j + 1
            i = matching(toks, j) if j < n and toks[j][0] == "{" else j + 1
            continue
        if t == "mod" and i + 2 < n and toks[i + 2][0] == "{":
            mods.append(True)
            i += 3
            continue
        if t == "{":
            mods.append(False)
        elif t == "}":
            if mods:
                mods.pop()
        elif t in ("crate", "super") and i + 1 < n and toks[i + 1][0] == "::":
            j = i
            if t == "super":
                supers = 0
                while j + 1 < n and toks[j][0] == "super" and toks[j + 1][0] == "::":
                    supers, j = supers + 1, j + 2
                if supers != sum(mods) + file_depth + 1:
                    i = j
                    continue
                via = "super::"
            else:
                j, via = i + 2, "crate::"
            if j < n and toks[j][0] == "{":
                end = matching(toks, j)
                k, at_start = j + 1, True
                while k < end - 1:
                    tk = toks[k][0]
                    if tk == "{":
                        k = matching(toks, k)
                        continue
                    if at_start and re.match(r"[A-Za-z_]", tk):
                        refs.append((tk, toks[k][1], via + "{" + tk + ", …}"))
                    at_start = tk == ","
                    k += 1
                i = end
                continue
            if j < n and re.match(r"[A-Za-z_]", toks[j][0]):
                refs.append((toks[j][0], toks[j][1], via + toks[j][0]))
            i = j + 1
            continue
        i += 1
    return refs


def reexports(toks, modules):
    """The names the root re-exports from each module: `pub use m::Name;`, `pub use m::{A, B as C};`."""
    names = {}
    i, n = 0, len(toks)
    depth = 0
    while i < n:
        t = toks[i][0]
        if t == "{":
            depth += 1
        elif t == "}":
            depth -= 1
        elif depth == 0 and t == "pub" and i + 1 < n:
            j = i + 1
            if toks[j][0] == "(":
                j = matching(toks, j)
            if j < n and toks[j][0] == "use":
                k = j + 1
                if k + 1 < n and toks[k][0] in ("crate", "self") and toks[k + 1][0] == "::":
                    k += 2
                m = toks[k][0] if k < n else ""
                if m in modules:
                    end = k
                    while end < n and toks[end][0] != ";":
                        end += 1
                    body = [x for x, _ in toks[k:end]]
                    # the last identifier of each leaf (after `as` where renamed)
                    leaves, cur = [], None
                    for x in body + [","]:
                        if x in (",", "}"):
                            if cur:
                                leaves.append(cur)
                            cur = None
                        elif re.match(r"[A-Za-z_]", x) and x != "as":
                            cur = x
                    for leaf in leaves:
                        if leaf != m and leaf != "self":
                            names[leaf] = m
                    i = end
                    continue
        i += 1
    return names


def module_of(rel):
    parts = rel.split(os.sep)
    if len(parts) == 1:
        if parts[0] in ("lib.rs", "main.rs"):
            return None, 0
        return parts[0][:-3], 0
    depth = len(parts) - 1 if parts[-1] != "mod.rs" else len(parts) - 2
    return parts[0], depth


def check_crate(name, src_dir):
    files = {}
    for d, _, fs in os.walk(src_dir):
        for f in fs:
            if f.endswith(".rs"):
                rel = os.path.relpath(os.path.join(d, f), src_dir)
                if rel.split(os.sep)[0] == "bin":
                    continue
                files[rel] = open(os.path.join(d, f), encoding="utf-8").read()
    modules = {module_of(rel)[0] for rel in files} - {None}
    roots = [r for r in ("lib.rs", "main.rs") if r in files]
    exported = {}
    for r in roots:
        exported.update(reexports(tokens(files[r]), modules))
    edges = {m: {} for m in modules}  # a -> b -> first (file, line, path)
    for rel, src in sorted(files.items()):
        mod, depth = module_of(rel)
        if mod is None:
            continue
        for ref, line, via in references(tokens(src), depth):
            target = ref if ref in modules else exported.get(ref)
            if target and target != mod and target not in edges[mod]:
                edges[mod][target] = (f"{rel}:{line}", via if ref in modules else f"{via} (re-exported from {target})")
    return modules, edges


def sccs(nodes, edges):
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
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
            out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def shortest_cycle(start, comp, edges):
    prev, queue = {start: None}, deque([start])
    while queue:
        v = queue.popleft()
        for w in sorted(edges[v]):
            if w == start:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                return list(reversed(path)) + [start]
            if w in comp and w not in prev:
                prev[w] = v
                queue.append(w)
    return None


failed = 0
checked = 0
for crate in sorted(os.listdir(crates_dir)):
    src_dir = os.path.join(crates_dir, crate, "src")
    if not os.path.isdir(src_dir):
        continue
    modules, edges = check_crate(crate, src_dir)
    checked += 1
    if show_graph:
        for a in sorted(edges):
            for b, (where, via) in sorted(edges[a].items()):
                print(f"{crate}: {a} → {b}: {where} ({via})")
    for comp in sccs(modules, edges):
        if len(comp) < 2:
            continue
        failed += 1
        seen = set()
        for m in comp:
            cyc = shortest_cycle(m, set(comp), edges)
            if not cyc:
                continue
            k = cyc[:-1].index(min(cyc[:-1]))
            key = tuple(cyc[k:-1] + cyc[:k])
            if key in seen:
                continue
            seen.add(key)
            canon = list(key) + [key[0]]
            print(f"{crate}: {' → '.join(canon)}")
            for a, b in zip(canon, canon[1:]):
                where, via = edges[a][b]
                print(f"    {a} → {b}: {where} ({via})")
print(f"check-import-cycles: {checked} crates, {failed} cycles (strongly connected components of more than one module)",
      file=sys.stderr)
sys.exit(1 if failed else 0)
