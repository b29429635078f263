#!/usr/bin/env python3
"""Deliberately injected bugs in the exploration rule (docs/reference/algorithm.md §3-4) against the tests of hacesak-hac.

Issue 14 asks that the recursive oracle (crates/hac/tests/equivalence.rs) catch injected mode-inheritance bugs;
issue 29 adds revision 3's surprise explorer and per-dimension mistakes (the oracle's toy task gives its
action and subgoal dimensions unequal ranges and offsets).
Each mutant below is a small edit of explore.rs, the coordinator or agent.rs. The script applies them one at a
time in a git worktree of HEAD (the checkout here is never touched), runs `cargo test --release -p hacesak-hac`
there, records which tests fail and undoes the edit. A mutant that no test catches is reported as such, and
the script then exits with status 1.

usage: scripts/research/oracle-mutants.py [--only NAME ...] [--out FILE.md]
The worktree is /tmp/hacesak-mutants (made again each run) and builds into the checkout's target folder.
It takes a few minutes a mutant on 2 cores.
"""
import argparse
import os
import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent.parent
WORK = pathlib.Path("/tmp/hacesak-mutants")
EXPLORE = "crates/hac/src/explore.rs"
COORD = "crates/hac/src/coordinator.rs"
AGENT = "crates/hac/src/agent.rs"
SHAPED = "crates/hac/src/shaped.rs"

# (name, what it breaks, file, [(text, replacement), ...]). Each text must occur exactly once in its file.
MUTANTS = [
    ("explore-child-free", "a level in Explore hands its child Free (Explore is not inherited)", EXPLORE,
     [("} else if p.sync && act == Act::Explorer {",
       "} else if p.sync && act == Act::Explorer && mode == Mode::Free {")]),
    ("no-explore-at-all",
     "a synchronized explorer decision hands its child Free (no sub-hierarchy is ever put in Explore)", EXPLORE,
     [("} else if p.sync && act == Act::Explorer {", "} else if false && p.sync && act == Act::Explorer {")]),
    ("test-child-free", "a level in Test hands its child Free (Test does not propagate down)", EXPLORE,
     [("return Decision { perturbed: false, chosen: Chooser::Test, child: Mode::Test };",
       "return Decision { perturbed: false, chosen: Chooser::Test, child: Mode::Free };")]),
    ("explore-beats-test", "a drawn test loses to inherited Explore (\"Test wins\" broken)", EXPLORE,
     [("let child = if tested {\n        Mode::Test\n    } else if p.sync && act == Act::Explorer {\n"
       "        Mode::Explore",
       "let child = if p.sync && act == Act::Explorer {\n        Mode::Explore\n    } else if tested {\n"
       "        Mode::Test")]),
    ("explore-draws-rho", "a level in Explore takes HAC's uniform action with probability rho (revision 1's Explore)",
     EXPLORE,
     [("(false, _) if rng.random::<f64>() < p.rho => Act::Uniform,",
       "_ if mode == Mode::Explore && rng.random::<f64>() < p.rho => Act::Uniform,\n"
       "        (false, _) if rng.random::<f64>() < p.rho => Act::Uniform,")]),
    ("fallback-swapped", "a synchronized Free level's fallback is greedy where it should be uniform, and the reverse",
     EXPLORE, [("_ if p.greedy_fallback => Act::Greedy,", "_ if !p.greedy_fallback => Act::Greedy,")]),
    ("lambda-drawn-first", "the draw order: the test draw comes before the gamma / rho draw", EXPLORE,
     [("    let act = match (p.sync, mode) {",
       "    let tested = rng.random::<f64>() < p.lambda;\n    let act = match (p.sync, mode) {"),
      ("    let tested = rng.random::<f64>() < p.lambda;\n    let child = if tested {\n        Mode::Test\n"
       "    } else if p.sync && act == Act::Explorer {",
       "    let child = if tested {\n        Mode::Test\n    } else if p.sync && act == Act::Explorer {")]),
    ("mode-per-decision",
     "a level's mode changes within its attempt sequence: after each decision it takes the mode it gave its child",
     COORD, [("        l.next_test[e] = d.child == Mode::Test;",
              "        l.next_test[e] = d.child == Mode::Test;\n        l.mode[e] = d.child;")]),
    ("mode-not-set", "a new attempt sequence keeps the level's previous mode instead of the one its parent gives",
     COORD, [("        l.mode[e] = mode;", "        let _ = mode;")]),
    ("top-explores", "the top level starts each episode in Explore instead of Free", COORD,
     [("if train { Mode::Free } else { Mode::Test }", "if train { Mode::Explore } else { Mode::Test }")]),
    ("greedy-fallback-level-0", "the greedy fallback reaches level 0 (level 0 greedy in training outside Test)",
     AGENT, [("greedy_fallback: cfg.sync_fallback == SyncFallback::Greedy && i > 0,",
              "greedy_fallback: cfg.sync_fallback == SyncFallback::Greedy,")]),
    ("uniform-hands-explore", "a synchronized level's uniform fallback puts its child in Explore too", EXPLORE,
     [("} else if p.sync && act == Act::Explorer {", "} else if p.sync && act != Act::Greedy {")]),
    ("lewis-as-perturbation", "Lewis's output is taken as a perturbation of the greedy action, not as the action",
     COORD, [("(ExplorerKind::Surprise, LewisOutput::Action) => Noise::Action(row(&self.lewis_out, r, ad)),",
              "(ExplorerKind::Surprise, LewisOutput::Action) => Noise::Surprise(row(&self.lewis_out, r, ad)),")]),
    ("ou-not-advanced", "the OU process is never advanced (its state stays at its reset value)", EXPLORE,
     [("state[d] += -p.ou_theta * state[d] + space.sigma * z;", "let _ = z;")]),
    # Revision 3's surprise explorer (docs/reference/algorithm.md §4.1, issue 29).
    ("clark-on-hindsight", "revision 3: the executed rows (Clark's data) hold the hindsight action, not the one taken",
     COORD, [("        let a = row(&l.action, e, ad);\n        levels.record(",
              "        let a: &[f32] = ha;\n        levels.record(")]),
    ("held-out-trained-on", "revision 3: held-out rows go to the training rows too (Clark trains on them)", SHAPED,
     [("            self.held.push(row);\n            return;",
       "            self.held.push(row);\n            self.train.push(row);\n            return;")]),
    ("m-not-averaging-1", "revision 3: the noise scales are sqrt(softmax(z)), whose squares average 1/d, not 1",
     SHAPED, [("*mj = (d * *pj / sum).sqrt();", "*mj = (*pj / sum).sqrt();")]),
    ("lewis-sees-new-clark", "revision 3: Lewis's step is computed through the Clarks after their step", SHAPED,
     [("        let lewis_grads = self.lewis_gradient(&ls, &a, &eps, b)?;\n", ""),
      ("        self.work = w;\n        if let Some(g) = lewis_grads {",
       "        self.work = w;\n        let lewis_grads = self.lewis_gradient(&ls, &a, &eps, b)?;\n"
       "        if let Some(g) = lewis_grads {")]),
    ("training-draw-on-env-stream",
     "revision 3: a draw of the explorer's (the held-out routing) is made on the environment's stream", EXPLORE,
     [("                *x += space.noise_std[d] * u;\n            }\n",
       "                *x += space.noise_std[d] * u;\n            }\n            let _route: f64 = rng.random();\n")]),
    # Per-dimension mistakes: one dimension's range used for all (the oracle's task has unequal ranges).
    ("ou-scale-dim0", "OU noise scaled by dimension 0's half-range in every dimension", EXPLORE,
     [("*x += space.half[d] * state[d];", "*x += space.half[0] * state[d];")]),
    ("gauss-scale-dim0", "Gaussian noise drawn with dimension 0's scale in every dimension", EXPLORE,
     [("                *x += space.noise_std[d] * z;", "                *x += space.noise_std[0] * z;")]),
    ("uniform-range-dim0", "uniform actions drawn over dimension 0's range in every dimension", EXPLORE,
     [("*x = rng.random_range(space.low[d]..=space.high[d]);", "*x = rng.random_range(space.low[0]..=space.high[0]);")]),
    ("shaped-scale-dim0", "revision 3: Lewis's shaped noise scaled by dimension 0's half-range in every dimension",
     EXPLORE, [("                *x += space.noise_std[d] * u;", "                *x += space.noise_std[0] * u;")]),
    ("clip-dim0", "actions clipped to dimension 0's bounds in every dimension", EXPLORE,
     [("        *x = x.clamp(space.low[d], space.high[d]);", "        *x = x.clamp(space.low[0], space.high[0]);")]),
]


def run(cmd, cwd, **kw):
    return subprocess.run(cmd, cwd=cwd, text=True, capture_output=True, **kw)


def failed_tests(output: str):
    """The tests cargo reports as failed, or a note that the mutant does not build."""
    names = sorted(set(re.findall(r"^test (\S+) \.\.\. FAILED$", output, re.M)))
    if "could not compile" in output:
        names.append("(does not compile)")
    return names


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help="run only these mutants")
    ap.add_argument("--out", help="write the markdown table here too")
    args = ap.parse_args()
    mutants = [m for m in MUTANTS if not args.only or m[0] in args.only]
    if args.only and len(mutants) != len(args.only):
        sys.exit(f"unknown mutant among {args.only}; known: {[m[0] for m in MUTANTS]}")
    if WORK.exists():
        run(["git", "worktree", "remove", "--force", str(WORK)], ROOT)
        shutil.rmtree(WORK, ignore_errors=True)
    r = run(["git", "worktree", "add", "--detach", str(WORK), "HEAD"], ROOT)
    if r.returncode != 0:
        sys.exit(r.stderr)
    # The checkout's target folder: the dependencies are built already, and the worktree's own crates get
    # artefacts of their own there (their path is part of their identity).
    env = {**os.environ, "CARGO_TARGET_DIR": str(ROOT / "target")}
    test = ["cargo", "test", "--release", "-p", "hacesak-hac", "--no-fail-fast"]
    rows = []
    try:
        base = run(test, WORK, env=env)
        if base.returncode != 0:
            sys.exit("the unmutated tests fail:\n" + base.stdout[-3000:] + base.stderr[-3000:])
        for name, what, file, edits in mutants:
            path = WORK / file
            text = path.read_text()
            mutated = text
            for old, new in edits:
                if mutated.count(old) != 1:
                    sys.exit(f"mutant {name}: its text occurs {mutated.count(old)} times in {file}")
                mutated = mutated.replace(old, new)
            path.write_text(mutated)
            r = run(test, WORK, env=env)
            path.write_text(text)
            caught = failed_tests(r.stdout + r.stderr) if r.returncode != 0 else []
            if r.returncode != 0 and not caught:
                caught = ["(tests fail; names not parsed)"]
            rows.append((name, what, caught))
            print(f"{name}: {'caught by ' + ', '.join(caught) if caught else 'NOT CAUGHT'}", flush=True)
    finally:
        run(["git", "worktree", "remove", "--force", str(WORK)], ROOT)
    table = ["| mutant | what it breaks | caught by |", "|---|---|---|"]
    for name, what, caught in rows:
        table.append(f"| `{name}` | {what} | {', '.join(f'`{c}`' for c in caught) if caught else '**not caught**'} |")
    commit = run(["git", "rev-parse", "--short", "HEAD"], ROOT).stdout.strip()
    head = [
        "# Injected bugs in the exploration rule, and the tests that catch them",
        "",
        f"Made by `scripts/research/oracle-mutants.py` at commit {commit}: each mutant, one at a time, is a small edit of",
        "the rule in a worktree of HEAD; `cargo test --release -p hacesak-hac` then lists the tests that fail.",
        "",
    ]
    md = "\n".join(head + table) + "\n"
    print(md)
    if args.out:
        pathlib.Path(args.out).write_text(md)
    sys.exit(0 if all(c for _, _, c in rows) else 1)


if __name__ == "__main__":
    main()
