#!/usr/bin/env python3
"""Rough census of the public items of the dmoc LIBRARY (a before/after number for a refactor).

Usage: python3 scripts/pub_items.py [--src src] [--top N]

What it counts, line by line, in the .rs files under SRC except SRC/main.rs and SRC/cli/**
(the binary crate):
- "pub": lines whose first token is `pub` followed by white space (leading `#[...]`
  attributes on the same line are skipped). That is every `pub fn|struct|enum|trait|type|
  const|static|mod|use|union` declaration, `pub` methods in impl blocks and `pub` named
  fields, wherever they are (also inside `mod tests` and macro_rules! bodies, where a `pub`
  line is counted once per definition, not per expansion). A multi-line `pub use a::{..};`
  is one line; tuple fields (`struct S(pub T);`) and `pub` not first on its line are not
  counted.
- "restricted": lines whose first token is `pub(crate)`, `pub(super)`, `pub(self)` or
  `pub(in ..)`, counted the same way, separately.
- Each counted line is also classified by the keyword after `pub`/`pub(..)` (skipping
  `unsafe`, `async`, `extern "..."`, `const` before `fn`): fn (free functions and methods),
  struct, enum, trait, type, const, static, mod, use, union, field (`pub name:`), other.
Comments (`//`, `///`, `//!`, `/* */`) and string literals are blanked first, so doc
examples and strings are never counted.
"""
import argparse, collections, os, re, sys
import signal
signal.signal(signal.SIGPIPE, signal.SIG_DFL)

LEX = re.compile(r'''(//[^\n]*|/\*(?:/\*.*?\*/|.)*?\*/|b?r(#*)".*?"\2|b?"(?:\\.|[^"\\])*"'''
                 r"""|'(?:\\(?:x\w\w|u\{\w+\}|.)|[^\\'\n])')|'?[A-Za-z_]\w*""", re.S)
LINE = re.compile(r'^\s*(?:#\[[^\]]*\]\s*)*pub(\((?:crate|super|self|in\b[^)]*)\))?(\s+|(?<=\))\s*)(.*)')
KINDS = ('fn', 'struct', 'enum', 'trait', 'type', 'const', 'static', 'mod', 'use', 'union')


def strip(src):
    """Blank comments, string and char literals, keeping line breaks."""
    return LEX.sub(lambda m: re.sub(r'[^\n]', ' ', m.group()) if m.group(1) else m.group(), src)


def kind(rest):
    """Classify what follows `pub ` / `pub(..) `."""
    rest = re.sub(r'^(?:(?:unsafe|async|default|extern\s*(?:"\s*")?)\s+|const\s+(?=(?:unsafe\s+)?fn\b))*',
                  '', rest)
    word = re.match(r'[A-Za-z_]\w*', rest)
    if word and word.group() in KINDS:
        return word.group()
    if word and re.match(r'[A-Za-z_]\w*\s*:(?!:)', rest):
        return 'field'
    return 'other'


def census(src):
    """{file: {'pub': Counter(kind), 'restricted': Counter(kind)}} for the library files."""
    out = {}
    for d, _, files in os.walk(src):
        for f in files:
            path = os.path.join(d, f)
            rel = os.path.relpath(path, src)
            if not f.endswith('.rs') or rel == 'main.rs' or rel.split(os.sep)[0] == 'cli':
                continue
            with open(path, encoding='utf-8') as fh:
                text = strip(fh.read())
            counts = {'pub': collections.Counter(), 'restricted': collections.Counter()}
            for line in text.split('\n'):
                m = LINE.match(line)
                if m and (m.group(1) or m.group(2)):
                    counts['restricted' if m.group(1) else 'pub'][kind(m.group(3))] += 1
            out[path] = counts
    return out


def breakdown(counter):
    order = KINDS + ('field', 'other')
    return ', '.join('%s %d' % (k, counter[k]) for k in order if counter[k])


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--src', default='src')
    p.add_argument('--top', type=int, default=0, metavar='N',
                   help='show only the N files with the most pub lines (default: all)')
    args = p.parse_args()
    if not os.path.isdir(args.src):
        p.error('no such directory: %s' % args.src)
    data = census(args.src)
    total = {v: sum((c[v] for c in data.values()), collections.Counter())
             for v in ('pub', 'restricted')}
    print('library (%s minus main.rs and cli/): %d files' % (args.src, len(data)))
    print('pub:        %5d  (%s)' % (sum(total['pub'].values()), breakdown(total['pub'])))
    print('restricted: %5d  (%s)  [pub(crate)/pub(super)/pub(self)/pub(in ..)]'
          % (sum(total['restricted'].values()), breakdown(total['restricted'])))
    rows = sorted(data.items(), key=lambda kv: (-sum(kv[1]['pub'].values()),
                                                -sum(kv[1]['restricted'].values()), kv[0]))
    if args.top > 0:
        rows = rows[:args.top]
    print('\n  pub  restricted  file')
    for path, c in rows:
        print('%5d  %10d  %s' % (sum(c['pub'].values()), sum(c['restricted'].values()), path))
    return 0


if __name__ == '__main__':
    sys.exit(main())
