#!/usr/bin/env python3
"""curve_phases.py RANGES NAME=RUN[,RUN...] ...: mean success of runs over ranges of steps.

RANGES is a comma-separated list of inclusive step ranges, e.g. 250-2000,2250-3000. Each NAME=RUN
list is one method: its runs' evaluation points (RUN/evaluations.jsonl, as plare train writes
them) inside a range are averaged over points and seeds. Prints a Markdown table, one row per
method, and, after the first method, one row per later method with its difference from the
first. CPL's windowed maximum (plare report) says how high a curve gets; this says where in
training it gets there: whether a method's lead over BC grows through its CPL phase or comes in
its first updates and fades (issue 14, "why a longer CPL phase helps plate-slide but not
sweep-into"). Python's standard library only.
"""
import json
import sys


def parse_ranges(text):
    ranges = []
    for part in text.split(','):
        lo, sep, hi = part.partition('-')
        if not sep or not lo.isdigit() or not hi.isdigit() or int(lo) > int(hi):
            sys.exit(f'curve_phases.py: range "{part}" is not FIRST-LAST (steps, FIRST <= LAST)')
        ranges.append((int(lo), int(hi)))
    return ranges


def points(run):
    path = f'{run}/evaluations.jsonl'
    try:
        with open(path) as f:
            rows = [json.loads(line) for line in f if line.strip()]
    except OSError as e:
        sys.exit(f'curve_phases.py: {path}: {e.strerror}')
    except json.JSONDecodeError as e:
        sys.exit(f'curve_phases.py: {path}: line {e.lineno}: not JSON ({e.msg})')
    for i, row in enumerate(rows, 1):
        if not isinstance(row.get('step'), int) or not isinstance(row.get('success_rate'), (int, float)):
            sys.exit(f'curve_phases.py: {path}: line {i}: no integer "step" and numeric "success_rate"')
    return rows


def phase_means(runs, ranges):
    rows = [row for run in runs for row in points(run)]
    means = []
    for lo, hi in ranges:
        inside = [row['success_rate'] for row in rows if lo <= row['step'] <= hi]
        if not inside:
            sys.exit(f'curve_phases.py: no evaluation point in steps {lo}-{hi} of {",".join(runs)}')
        means.append(100.0 * sum(inside) / len(inside))
    return means


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__.split('\n')[0])
    ranges = parse_ranges(sys.argv[1])
    methods = []
    for arg in sys.argv[2:]:
        name, sep, runs = arg.partition('=')
        if not sep or not name or not runs:
            sys.exit(f'curve_phases.py: "{arg}" is not NAME=RUN[,RUN...]')
        methods.append((name, runs.split(',')))
    table = [(name, len(runs), phase_means(runs, ranges)) for name, runs in methods]
    print('| method | seeds | ' + ' | '.join(f'steps {lo}-{hi}' for lo, hi in ranges) + ' |')
    print('|---|---:|' + '---:|' * len(ranges))
    for name, seeds, means in table:
        print(f'| {name} | {seeds} | ' + ' | '.join(f'{m:.1f} %' for m in means) + ' |')
    base_name, _, base = table[0]
    for name, _, means in table[1:]:
        print(f'| {name} - {base_name} | | '
              + ' | '.join(f'{m - b:+.1f}' for m, b in zip(means, base)) + ' |')


if __name__ == '__main__':
    main()
