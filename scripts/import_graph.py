#!/usr/bin/env python3
"""File-level import graph of the Rust sources under src/, and its cycles ("circles").

Usage: python3 scripts/import_graph.py [--src src] [--dot FILE] [--quiet] [--verbose]
                                       [--loose] [--self-test]
Exit status 1 if the graph has a cycle, else 0. Rules:
- Nodes are the .rs files under SRC. `crate::a::b` is SRC/a/b.rs or SRC/a/b/mod.rs; SRC/lib.rs
  is the library root. SRC/main.rs and SRC/cli/** form the binary crate (root main.rs): there
  `crate::` is main.rs and its `mod cli;` children, `dmoc::` is the library. Inline modules
  (`mod tests { .. }`) belong to their file, so `use super::*;` in a test module is a self edge.
  `#[path]` and SRC/bin/ are not handled.
- Comments (`//`, `///`, `//!`, `/* */` with one level of nesting), string, raw string and char
  literals are blanked first: doc links such as [`crate::nlp::Status`] are not dependencies.
- Uses: every leaf of every `use` declaration, at any depth, `#[cfg]`-guarded or not, groups
  included (`use crate::a::{b, c::{d, E}}`, `self`, `super::super::`, `as`, globs). Relative
  paths (`use driver::Backend;`) are resolved in the declaring module's scope (child modules,
  items, imports); a first segment not found there is an external crate.
- Path expressions: paths in code starting with `crate::`, `super::`, `self::` (and `dmoc::`
  in the binary), e.g. `crate::moo::front::FrontState::new(..)`, `super::build(pf)`.
  Also paths starting with a module name in scope (`cli::hs::run(a)`; not with --loose).
- An edge goes from the using file to the file that DEFINES the item. Each module's index
  holds its module-level items (struct, enum, trait, fn, type, const, static, union,
  macro_rules!, `mod` children; `#[macro_export]` macros also at the crate root), then its
  `use` bindings (pub or not; the first that resolves wins, e.g. between #[cfg] alternatives),
  then its globs; a non-final segment prefers a child module. Re-exports are thus followed to
  the definition. A path naming a module goes to the module's file; `Type::f`, `Enum::Variant`
  stop at the type's file; a glob goes to the globbed module's (or enum's) file. An unresolved
  name falls back to the deepest module file reached (listed by --verbose).
- `mod x;` is not an edge. `pub use` / `pub(..) use` are re-exports (bookkeeping), not edges;
  private `use` leaves and path expressions are edges. A `pub use` is also an edge when its
  name occurs in the file's code (not with --loose) (outside `use`, not after `.`, `::` or an
  item keyword): a rough test of "mod.rs also uses X" (local names can shadow it).
- Edges to external crates (std, nalgebra, serde, ...) and self edges are ignored. A cycle is a
  strongly connected component of more than one file; for each edge inside it the `use`
  leaves / paths that created it are printed as file:line.
"""
import argparse, os, re, sys, tempfile

IDENT = re.compile(r"[A-Za-z_]\w*$")
TOKEN = re.compile(r"'[A-Za-z_]\w*|\d\w*|[A-Za-z_]\w*|::|\S")
# group 1: a comment (one level of /* */ nesting), (raw/byte) string or char literal to blank;
# otherwise an identifier or lifetime, matched so that `br"`, `r#"` are only seen at a word start.
LEX = re.compile(r'''(//[^\n]*|/\*(?:/\*.*?\*/|.)*?\*/|b?r(#*)".*?"\2|b?"(?:\\.|[^"\\])*"'''
                 r"""|'(?:\\(?:x\w\w|u\{\w+\}|.)|[^\\'\n])')|'?[A-Za-z_]\w*""", re.S)
ITEMS = {'fn', 'struct', 'enum', 'trait', 'type', 'const', 'static', 'union'}
KEYWORDS = ITEMS | {'mod', 'use', 'pub', 'crate', 'super', 'self', 'Self', 'unsafe', 'extern',
                    'async', 'impl', 'for', 'in', 'as', 'where', 'let', 'mut', 'ref', 'dyn',
                    'match', 'if', 'else', 'return', 'move', 'loop', 'while'}


def strip(src):
    """Blank comments, string and char literals, keeping line breaks."""
    return LEX.sub(lambda m: re.sub(r'[^\n]', ' ', m.group()) if m.group(1) else m.group(), src)


def use_leaves(toks):
    """Leaves of a use tree: [(segments, alias, is_glob, line)]; `a::{self}` gives segs [a]."""
    toks = toks + [(';', 0)]
    out = []

    def tree(i, prefix):
        segs = list(prefix)
        if toks[i][0] == '::':
            i += 1
        while True:
            t, ln = toks[i]
            if t == '{':
                i += 1
                while toks[i][0] not in ('}', ';'):
                    i = tree(i, segs)
                    i += toks[i][0] == ','
                return i + 1
            if t == '*' or not IDENT.match(t):
                if t == '*':
                    out.append((segs, None, True, ln))
                return i + 1
            segs, i = segs + [t], i + 1
            if toks[i][0] == '::':
                i += 1
                continue
            alias, i = (toks[i + 1][0], i + 2) if toks[i][0] == 'as' else (None, i)
            out.append((segs[:-1] if segs[-1] == 'self' else segs, alias, False, ln))
            return i
    tree(0, [])
    return out


class Mod:
    def __init__(self, file):
        self.file, self.items, self.children, self.binds, self.globs = file, {}, set(), {}, []


class Graph:
    def __init__(self, src, relative=False, used_reexports=False):
        self.src, self.relative, self.used_reexports = src, relative, used_reexports
        self.mods, self.refs, self.edges, self.fallbacks = {}, [], {}, []
        files = sorted(os.path.relpath(os.path.join(d, f), src)
                       for d, _, fs in os.walk(src) for f in fs if f.endswith('.rs'))
        self.files = [os.path.join(src, f) for f in files]
        for f in files:
            parts = f[:-3].split(os.sep)
            crate = 'bin' if parts[0] in ('main', 'cli') else 'lib'
            if parts[-1] == 'mod' or parts in (['lib'], ['main']):
                parts = parts[:-1]
            self.mods[(crate, tuple(parts))] = Mod(os.path.join(src, f))
        for key, m in list(self.mods.items()):
            self.parse(m.file, key)
        for r in self.refs:
            self.add_edge(*r)

    def parse(self, file, key):
        with open(file, encoding='utf-8') as fh:
            text = strip(fh.read())
        toks = [(t, n) for n, line in enumerate(text.split('\n'), 1)
                for t in TOKEN.findall(line)] + [('', 0)]
        stack, macro_export, in_use, pub_names, i = [], False, set(), [], 0
        while i < len(toks) - 1:
            t, ln = toks[i]
            nxt, prev = toks[i + 1][0], toks[i - 1][0] if i else ''
            scope = next((s for s in reversed(stack) if s), key)
            modlevel = not stack or stack[-1] is not None
            m = self.mods[scope]
            if t == '{':
                stack.append(scope if prev == 'extern' else None)
            elif t == '}':
                stack = stack[:-1]
            elif t == 'mod' and modlevel and IDENT.match(nxt):
                m.children.add(nxt)
                if toks[i + 2][0] == '{':
                    child = (scope[0], scope[1] + (nxt,))
                    self.mods[child] = Mod(file)
                    stack.append(child)
                    i += 3
                    continue
            elif t in ITEMS and modlevel and IDENT.match(nxt) and nxt not in KEYWORDS \
                    and (t != 'union' or toks[i + 2][0] in ('{', '<')):
                m.items.setdefault(nxt, file)
            elif t == 'macro_rules' and nxt == '!':
                for k in [scope] + [(key[0], ())] * macro_export:
                    self.mods[k].items.setdefault(toks[i + 2][0], file)
            elif t == 'use' and prev != '::':
                j = i + 1
                while toks[j][0] not in (';', ''):
                    j += 1
                vis = prev == 'pub' or (prev == ')' and 'pub' in
                                        [x for x, _ in toks[max(0, i - 6):i]])
                in_use.update(range(i, j))
                for segs, alias, glob, line in use_leaves(toks[i + 1:j]):
                    name = alias or (segs[-1] if segs else None)
                    if modlevel and glob:
                        m.globs.append((scope, segs))
                    elif modlevel and name and name != '_':
                        m.binds.setdefault(name, []).append((scope, segs))
                    why = '%s:%d: %suse %s%s%s' % (file, line, 'pub ' * vis, '::'.join(segs),
                                                   '::*' * glob, alias and ' as ' + alias or '')
                    if not vis:
                        self.refs.append((file, scope, segs, why, False))
                    elif name and not glob:
                        pub_names.append((name, scope, segs, why))
                i = j
            elif nxt == '::' and prev not in ('::', '.') and IDENT.match(toks[i + 2][0]) and (
                    t in ('crate', 'super', 'self') or (t == 'dmoc' and key[0] == 'bin')
                    or (self.relative and t[0].islower() and t not in KEYWORDS)):
                segs, j = [t], i
                while toks[j + 1][0] == '::' and IDENT.match(toks[j + 2][0]):
                    segs.append(toks[j + 2][0])
                    j += 2
                rel = t not in ('crate', 'super', 'self', 'dmoc')
                why = '%s:%d: path %s' % (file, ln, '::'.join(segs))
                self.refs.append((file, scope, segs, why, rel))
                i = j
            if t in (';', '{', '}'):
                macro_export = False
            elif t == 'macro_export' and prev == '[':
                macro_export = True
            i += 1
        if self.used_reexports:
            own = {t for k, (t, _) in enumerate(toks) if k not in in_use
                   and (k == 0 or toks[k - 1][0] not in ITEMS | {'.', '::', 'mod'})}
            for name, scope, segs, why in pub_names:
                if name in own:
                    self.refs.append((file, scope, segs, why + '  (used in own code)', False))

    def resolve(self, scope, segs, seen=frozenset(), mod_head=False):
        """-> ('mod', key) / ('item', file) plus ok flag, or None for an external path."""
        crate, cur, rest = scope[0], scope, list(segs)
        if rest and (rest[0] == 'crate' or (rest[0] == 'dmoc' and crate == 'bin')):
            cur, rest = ('lib' if rest[0] == 'dmoc' else crate, ()), rest[1:]
        elif rest and rest[0] in ('self', 'super'):
            while rest and rest[0] in ('self', 'super'):
                if rest.pop(0) == 'super':
                    cur = (crate, cur[1][:-1])
        elif rest:
            r = self.lookup(scope, rest[0], len(rest) > 1, seen)
            if r is None or (mod_head and r[0] != 'mod'):
                return None
            if r[0] == 'item' or not r[2]:
                return r
            cur, rest = r[1], rest[1:]
        state = ('mod', cur)
        for k, s in enumerate(rest):
            if state[0] == 'item':
                break
            r = self.lookup(state[1], s, k < len(rest) - 1, seen)
            if r is None or not r[2]:
                return r or state + (False,)
            state = r[:2]
        return state + (True,)

    def lookup(self, key, name, prefer_mod, seen):
        """`name` in module `key` -> like resolve; ok=False when only a re-export led part way."""
        m = self.mods.get(key)
        if m is None or (key, name) in seen:
            return None
        seen = seen | {(key, name)}
        child = ('mod', (key[0], key[1] + (name,)), True) if name in m.children else None
        if prefer_mod and child:
            return child
        if name in m.items:
            return ('item', m.items[name], True)
        partial = None
        for scope, segs in m.binds.get(name, []):
            r = self.resolve(scope, segs, seen)
            if r and r[2]:
                return r
            partial = partial or r
        if child:
            return child
        for scope, segs in m.globs:
            r = self.resolve(scope, segs, seen)
            if r and r[2] and r[0] == 'mod':
                r = self.lookup(r[1], name, prefer_mod, seen)
                if r and r[2]:
                    return r
        return partial

    def add_edge(self, file, scope, segs, why, rel):
        r = self.resolve(scope, segs, mod_head=rel)
        if r is None:
            return
        kind, target, ok = r
        if kind == 'mod':
            target, ok = (self.mods[target].file, ok) if target in self.mods else (None, False)
        if not ok:
            self.fallbacks.append('%s  -> %s' % (why, target or 'unknown module'))
        if target and target != file:
            self.edges.setdefault((file, target), []).append(why)

    def cycles(self):
        """Strongly connected components with more than one file, each sorted."""
        succ = {f: {b for a, b in self.edges if a == f} for f in self.files}
        reach = {}
        for f in self.files:
            reach[f], todo = set(), [f]
            while todo:
                new = succ[todo.pop()] - reach[f]
                reach[f] |= new
                todo += new
        comps = {tuple(sorted(w for w in reach[f] if f in reach[w])) for f in self.files}
        return sorted(list(c) for c in comps if len(c) > 1)


def report(g, args):
    rel = lambda f: os.path.relpath(f, os.path.dirname(os.path.normpath(g.src)) or '.')
    comps = g.cycles()
    if args.verbose:
        print('unresolved (fell back to the deepest module file):\n  '
              + '\n  '.join(g.fallbacks or ['(none)']))
    if not args.quiet:
        for n, comp in enumerate(comps, 1):
            print('cycle %d: %s' % (n, '  '.join(rel(f) for f in comp)))
            for (a, b), whys in sorted(g.edges.items()):
                if a in comp and b in comp:
                    print('  %s -> %s' % (rel(a), rel(b)))
                    shown = whys if args.verbose else whys[:4]
                    print('\n'.join('      ' + w for w in shown))
                    if len(whys) > len(shown):
                        print('      (+%d more, see --verbose)' % (len(whys) - len(shown)))
    if args.dot:
        inside = {(a, b) for c in comps for a in c for b in c}
        with open(args.dot, 'w') as fh:
            fh.write('digraph imports {\n  rankdir=LR; node [shape=box, fontsize=10];\n')
            fh.write(''.join('  "%s";\n' % rel(f) for f in g.files))
            fh.write(''.join('  "%s" -> "%s"%s;\n' % (rel(a), rel(b), ' [color=red]' * (
                (a, b) in inside)) for a, b in sorted(g.edges)) + '}\n')
    print('%d files, %d edges, %d cycles' % (len(g.files), len(g.edges), len(comps)))
    return 1 if comps else 0


def self_test():
    tree = {
        'lib.rs': 'pub mod a;\npub mod b;\npub mod c;\npub mod d;\npub use c::Thing;\n'
                  '#[macro_export]\nmacro_rules! m { () => {} }\n',
        'a.rs': 'use crate::b::Bee; // use crate::d::Dee;\npub struct Aye;\n',
        'b.rs': 'pub struct Bee;\npub fn f() { let _ = crate::a::Aye; let _ = "crate::d::Dee"; }\n'
                '#[cfg(test)]\nmod tests {\n    use super::*;\n    use crate::{Thing, m};\n}\n',
        'c/mod.rs': 'mod inner;\npub use inner::{Thing, Gen};\npub(crate) fn helper() {}\n',
        'c/inner.rs': 'use super::{helper, super::m};\npub struct Thing;\n/* crate::a::Aye */\n',
        'd.rs': 'use crate::{c::{self, Gen}, Thing as T};\npub struct Dee;\n'
                'pub use crate::b::Bee;\n',
        'main.rs': 'mod cli;\nuse dmoc::{Thing, d::Bee};\nfn main() { cli::x::run(); }\n',
        'cli/mod.rs': 'pub mod x;\n',
        'cli/x.rs': 'pub fn run() { let _ = dmoc::d::Dee; let _ = crate::cli::x::run; }\n',
    }
    with tempfile.TemporaryDirectory() as tmp:
        for name, body in tree.items():
            os.makedirs(os.path.dirname(os.path.join(tmp, name)), exist_ok=True)
            with open(os.path.join(tmp, name), 'w') as fh:
                fh.write(body)
        rel = lambda fs: tuple(os.path.relpath(f, tmp) for f in fs)
        g, g2 = Graph(tmp), Graph(tmp, relative=True)
        got, got2 = set(map(rel, g.edges)), set(map(rel, g2.edges))
        comps = [list(rel(c)) for c in g.cycles()]
    want = {('a.rs', 'b.rs'), ('b.rs', 'a.rs'), ('b.rs', 'c/inner.rs'), ('b.rs', 'lib.rs'),
            ('c/inner.rs', 'c/mod.rs'), ('d.rs', 'c/mod.rs'), ('d.rs', 'c/inner.rs'),
            ('main.rs', 'c/inner.rs'), ('cli/x.rs', 'd.rs'), ('c/inner.rs', 'lib.rs'),
            ('main.rs', 'b.rs')}
    ok = got == want and comps == [['a.rs', 'b.rs']] and len(g.fallbacks) == 1 \
        and got2 == want | {('main.rs', 'cli/x.rs')}
    print('self-test %s' % ('passed' if ok else 'FAILED'))
    if not ok:
        print('  missing %s\n  extra %s\n  cycles %s\n  fallbacks %s\n  relative %s' % (
            sorted(want - got), sorted(got - want), comps, g.fallbacks, sorted(got2 - got)))
    return 0 if ok else 1


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--src', default='src')
    p.add_argument('--dot', metavar='FILE', help='write the graph in Graphviz format')
    p.add_argument('--quiet', action='store_true', help='print the summary line only')
    p.add_argument('--verbose', action='store_true', help='list fallbacks and all edge sources')
    p.add_argument('--loose', action='store_true',
                   help='no relative paths (cli::hs::run(a)), no used re-exports as edges')
    p.add_argument('--self-test', action='store_true')
    args = p.parse_args()
    if args.self_test:
        return self_test()
    if not os.path.isdir(args.src):
        p.error('no such directory: %s' % args.src)
    strict = not args.loose
    return report(Graph(args.src, strict, strict), args)


if __name__ == '__main__':
    sys.exit(main())
